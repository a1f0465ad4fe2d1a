"""Evaluation of dynamics models against the simulator's recorded sequences (paper Fig. 6, right):
open-loop rollouts from each sequence's first state through its recorded actions, with the
average and maximum deviation from the simulator at every step; and one-step deviations over
every recorded step."""

from __future__ import annotations

import csv
import pathlib
from dataclasses import dataclass

import numpy as np
import torch

from rope_learning.dynamics.data import DynamicsSequences
from rope_learning.dynamics.rollout import deviations, rollout


@dataclass
class RolloutCurves:
    average_m: np.ndarray  # (S, H): sequence s, step 1..H
    maximum_m: np.ndarray  # (S, H)
    one_step_average_m: float  # over every recorded step
    one_step_maximum_m: float

    def summary(self) -> dict[str, float]:
        h = self.average_m.shape[1]
        return {
            "one_step_avg_dev_m": self.one_step_average_m,
            "one_step_max_dev_m": self.one_step_maximum_m,
            "rollout_avg_dev_1_m": float(self.average_m[:, 0].mean()),
            f"rollout_avg_dev_{h}_m": float(self.average_m[:, -1].mean()),
            "rollout_max_dev_1_m": float(self.maximum_m[:, 0].mean()),
            f"rollout_max_dev_{h}_m": float(self.maximum_m[:, -1].mean()),
        }


@torch.no_grad()
def one_step_deviations(
    model: torch.nn.Module, data: DynamicsSequences, device: str = "cpu", chunk: int = 4096
) -> tuple[float, float]:
    """Mean (average, maximum) deviation of one-step predictions over every recorded step."""
    windows = data.windows(1)
    avg_sum, max_sum = 0.0, 0.0
    for part in windows.split(chunk):
        seq, t = part[:, 0], part[:, 1]
        predicted = model(
            data.states[seq, t].to(device),
            data.grasp_nodes[seq, t].to(device),
            data.displacements_m[seq, t].to(device),
        ).cpu()
        avg, mx = deviations(predicted, data.states[seq, t + 1])
        avg_sum += float(avg.sum())
        max_sum += float(mx.sum())
    return avg_sum / len(windows), max_sum / len(windows)


@torch.no_grad()
def evaluate_rollouts(
    model: torch.nn.Module,
    data: DynamicsSequences,
    horizon: int,
    device: str = "cpu",
    chunk: int = 1024,
) -> RolloutCurves:
    if not 1 <= horizon <= data.steps:
        raise ValueError(f"horizon is {horizon}, expected 1..{data.steps} (the dataset's steps)")
    model.eval()
    averages, maxima = [], []
    for index in torch.arange(data.num_sequences).split(chunk):
        predicted = rollout(
            model,
            data.states[index, 0].to(device),
            data.grasp_nodes[index, :horizon].to(device),
            data.displacements_m[index, :horizon].to(device),
        ).cpu()
        avg, mx = deviations(predicted, data.states[index, 1 : horizon + 1])
        averages.append(avg)
        maxima.append(mx)
    one_avg, one_max = one_step_deviations(model, data, device)
    return RolloutCurves(torch.cat(averages).numpy(), torch.cat(maxima).numpy(), one_avg, one_max)


def write_curves_csv(curves: dict[str, RolloutCurves], path: pathlib.Path) -> None:
    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(
            [
                "model",
                "step",
                "avg_dev_mean_m",
                "avg_dev_std_m",
                "max_dev_mean_m",
                "max_dev_std_m",
                "sequences",
            ]
        )
        for name, c in curves.items():
            for step in range(c.average_m.shape[1]):
                writer.writerow(
                    [
                        name,
                        step + 1,
                        f"{c.average_m[:, step].mean():.6f}",
                        f"{c.average_m[:, step].std():.6f}",
                        f"{c.maximum_m[:, step].mean():.6f}",
                        f"{c.maximum_m[:, step].std():.6f}",
                        c.average_m.shape[0],
                    ]
                )


def plot_curves(curves: dict[str, RolloutCurves], path: pathlib.Path, title: str) -> None:
    """Solid: average deviation, dashed: maximum deviation, shaded: one standard deviation of the
    average over sequences; every model on one plot."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5))
    for i, (name, c) in enumerate(curves.items()):
        colour = f"C{i}"
        steps = np.arange(1, c.average_m.shape[1] + 1)
        mean, std = 100 * c.average_m.mean(0), 100 * c.average_m.std(0)
        ax.plot(steps, mean, "-", color=colour, label=f"{name}: average")
        ax.fill_between(steps, mean - std, mean + std, color=colour, alpha=0.15, linewidth=0)
        ax.plot(steps, 100 * c.maximum_m.mean(0), "--", color=colour, label=f"{name}: maximum")
    ax.set_xlabel("steps (open loop, recorded actions)")
    ax.set_ylabel("deviation from the simulator (cm)")
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, ncol=2)
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
