"""Training loop for the dynamics models (paper Appendix III): the one-step loss, optionally a
multi-step rollout loss, validation every epoch, a checkpoint every epoch that an interrupted run
resumes from, and a loss-curve PNG.

Loss (``loss``): ``mse``, the mean over nodes of the squared distance between the predicted and the
recorded next position in cm^2 (the paper's), or ``distance``, the mean over nodes of the distance
itself in cm (smoothed within 0.1 mm of zero): the average deviation, the metric the evaluation
reports, which does not let the many nodes far from the grasp that barely move carry small
errors for free. With ``rollout_steps`` R > 1, the model is rolled R steps through the recorded
actions from its own predictions and the loss is averaged over the R steps; ``detach_every`` N
> 0 cuts the backpropagation through that rollout every N steps (the loss still sees all R
states the model drifted into, the gradients run back at most N steps).
"""

from __future__ import annotations

import math
import pathlib
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from rope_learning.dynamics.data import (
    DynamicsSequences,
    fraction_of,
    load_sequences,
    split_by_shard,
)
from rope_learning.dynamics.features import apply_planar_transform, random_planar_transform
from rope_learning.dynamics.models import CHECKPOINT_KIND, build_dynamics_model
from rope_learning.dynamics.rollout import deviations, rollout
from rope_learning.training import distributed
from rope_learning.training.checkpoints import load_init_weights
from rope_learning.training.curves import curve_figure, epochs_of, plot_training_loss, save_curves
from rope_learning.training.devices import autocast, check_amp, to_device
from rope_learning.training.fit import FitRun, progress_bar, set_learning_rate
from rope_learning.training.run import options_from_dict

CM = 0.01


@dataclass
class TrainOptions:
    epochs: int = 20
    steps_per_epoch: int = 0  # 0: one pass over the training windows per epoch
    batch_size: int = 256
    learning_rate: float = 1e-3
    final_learning_rate_fraction: float = 0.05  # cosine decay to this fraction of the start
    weight_decay: float = 0.0
    rollout_steps: int = 1
    detach_every: int = 0  # > 0: truncated backpropagation through the rollout, every N steps
    loss: str = "mse"  # or "distance"
    fraction: float = 1.0
    validation_fraction: float = 0.1
    validation_windows: int = 20000  # one-step validation on at most this many steps
    validation_horizon: int = 10
    augment: bool = True
    grad_clip: float = 1.0
    seed: int = 0
    # torch.compile the training forward and backward: about 5 times faster steps for the bi-LSTM
    # on a CPU, after a compilation of a minute or two (so not for tiny runs). Batches then all
    # have batch_size windows (a last, smaller one is dropped) so that it compiles once.
    compile: bool = False
    # Mixed precision of the forward passes: "none" or "bf16" (torch.autocast; the loss and the
    # optimizer stay in float32).
    amp: str = "none"

    @classmethod
    def from_dict(cls, values: dict[str, Any], source: str = "options") -> TrainOptions:
        options = options_from_dict(cls, values, source)
        if options.detach_every < 0:
            raise ValueError(f"{source}: detach_every is {options.detach_every}, expected >= 0")
        if options.loss not in LOSSES:
            raise ValueError(
                f"{source}: loss is {options.loss!r}, expected one of {sorted(LOSSES)}"
            )
        return options


def mse_loss(predicted: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    return (((predicted - target) / CM) ** 2).sum(-1).mean()


def distance_loss(predicted: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    squared = (((predicted - target) / CM) ** 2).sum(-1)
    return (squared + 0.01**2).sqrt().mean()


LOSSES = {"mse": mse_loss, "distance": distance_loss}
LOSS_UNITS = {"mse": "cm^2", "distance": "cm"}


def batch_loss(
    model: torch.nn.Module,
    data: DynamicsSequences,
    windows: torch.Tensor,
    rollout_steps: int,
    generator: torch.Generator | None,
    device: torch.device,
    loss: str = "mse",
    rows: torch.Tensor | None = None,
    amp: str = "none",
    detach_every: int = 0,
) -> torch.Tensor:
    """The loss of the global batch ``windows`` (B, 2: sequence, first step), or of its
    ``rows`` only (a data-parallel process's part), with the augmentation drawn for the whole
    batch either way."""
    transform = random_planar_transform(len(windows), generator) if generator is not None else None
    if rows is not None:
        windows = windows[rows]
        transform = transform[rows] if transform is not None else None
    seq, first = windows[:, 0], windows[:, 1]
    steps = first[:, None] + torch.arange(rollout_steps)[None]
    states = data.states[seq[:, None], torch.cat([steps, steps[:, -1:] + 1], 1)]  # (B, R+1, 65, 2)
    nodes = data.grasp_nodes[seq[:, None], steps]
    deltas = data.displacements_m[seq[:, None], steps]
    if transform is not None:
        states = apply_planar_transform(transform, states)
        deltas = apply_planar_transform(transform, deltas)
    states, nodes, deltas = to_device(device, states, nodes, deltas)
    with autocast(device, amp):
        predicted = rollout(model, states[:, 0], nodes, deltas, detach_every)
    return LOSSES[loss](predicted.float(), states[:, 1:])


def rollout_loss(model: torch.nn.Module, *args: Any, **kwargs: Any) -> torch.Tensor:
    """``batch_loss`` with the model first, for a data-parallel LossModule."""
    return batch_loss(model, *args, **kwargs)


@torch.no_grad()
def validate(
    model: torch.nn.Module, data: DynamicsSequences, options: TrainOptions, device: torch.device
) -> dict[str, float]:
    """One-step deviations on (a seeded subset of) the validation steps, and the open-loop
    deviation after ``validation_horizon`` steps from each sequence's first state."""
    model.eval()
    windows = data.windows(1)
    if len(windows) > options.validation_windows:
        g = torch.Generator().manual_seed(1234)
        windows = windows[torch.randperm(len(windows), generator=g)[: options.validation_windows]]
    averages, maxima = [], []
    for chunk in windows.split(2048):
        seq, t = chunk[:, 0], chunk[:, 1]
        pred = model(
            data.states[seq, t].to(device),
            data.grasp_nodes[seq, t].to(device),
            data.displacements_m[seq, t].to(device),
        )
        avg, mx = deviations(pred.cpu(), data.states[seq, t + 1])
        averages.append(avg)
        maxima.append(mx)
    horizon = min(options.validation_horizon, data.steps)
    predicted = rollout(
        model,
        data.states[:, 0].to(device),
        data.grasp_nodes[:, :horizon].to(device),
        data.displacements_m[:, :horizon].to(device),
    ).cpu()
    avg_h, _ = deviations(predicted[:, -1], data.states[:, horizon])
    model.train()
    return {
        "val_one_step_avg_dev_m": float(torch.cat(averages).mean()),
        "val_one_step_max_dev_m": float(torch.cat(maxima).mean()),
        f"val_rollout_{horizon}_avg_dev_m": float(avg_h.mean()),
    }


def plot_history(history: list[dict[str, float]], path: pathlib.Path, title: str) -> None:
    fig, ax = curve_figure(2)
    plot_training_loss(ax[0], history, "training loss")
    epochs = epochs_of(history)
    ax[1].plot(epochs, [1000 * h["val_one_step_avg_dev_m"] for h in history], "o-", label="1 step")
    key = next((k for k in history[-1] if k.startswith("val_rollout_")), None)
    if key:
        ax[1].plot(
            epochs,
            [1000 * h[key] for h in history],
            "s-",
            label=key.split("_")[2] + " steps, open loop",
        )
    ax[1].set_xlabel("epoch")
    ax[1].set_ylabel("validation average deviation (mm)")
    ax[1].legend()
    save_curves(fig, ax, path, title)


def train_dynamics(
    model_config: dict[str, Any],
    options: TrainOptions,
    data_path: str | pathlib.Path,
    out_path: str | pathlib.Path,
    device: str = "cpu",
    resume: bool = True,
    progress: bool = True,
    log: Callable[[str], None] = print,
    init_path: str | pathlib.Path | None = None,
    world: distributed.World | None = None,
) -> dict[str, Any]:
    """Trains a model and writes ``out_path`` (the checkpoint, rewritten every epoch) and
    ``out_path`` with suffix .png (the loss curves). Returns the final metrics.

    ``init_path``: start from the weights of another checkpoint of the same config (for example a
    one-step run continued with a rollout loss); its name goes into the checkpoint.

    When ``out_path`` holds a checkpoint of the same config and options (and ``resume``), training
    continues after its last finished epoch; a different config or options is an error.

    Under torchrun (``world``, by default the one ``distributed.setup`` joined) each process
    trains on its rows of every global batch of ``batch_size`` windows and rank 0 validates and
    writes; see ``rope_learning.training.distributed``."""
    out_path = pathlib.Path(out_path)
    world = world or distributed.current()
    log, progress = world.log(log), progress and world.main
    check_amp(options.amp, device)
    torch.manual_seed(options.seed)
    dev = torch.device(device)
    data, attrs = load_sequences(data_path)
    train_index, val_index = split_by_shard(
        data.num_sequences, int(attrs.get("shard_size", 50)), options.validation_fraction
    )
    train_index = fraction_of(train_index, options.fraction, options.seed)
    train_data, val_data = data.subset(train_index), data.subset(val_index)
    if len(val_index) == 0:
        val_data = train_data
    model = build_dynamics_model(model_config)
    if init_path is not None:
        load_init_weights(init_path, CHECKPOINT_KIND, model, model_config)
        log(f"starting from the weights of {init_path}")
    model = model.to(dev)
    parameters = list(model.parameters())
    if not parameters:
        raise ValueError(f"model {model_config['model']!r} has nothing to train")
    optimizer = torch.optim.AdamW(
        parameters, lr=options.learning_rate, weight_decay=options.weight_decay
    )
    run = FitRun(
        out_path, CHECKPOINT_KIND, model_config, options, model, optimizer, log, resume=resume
    )
    windows = train_data.windows(options.rollout_steps)
    whole_batches = len(windows) // options.batch_size if options.compile else None
    steps_per_epoch = (
        options.steps_per_epoch or whole_batches or math.ceil(len(windows) / options.batch_size)
    )
    train_model = world.wrap(
        distributed.LossModule(torch.compile(model) if options.compile else model, rollout_loss)
    )
    total_steps = steps_per_epoch * options.epochs
    log(
        f"training {model_config['model']} on {train_data.num_sequences} sequences "
        f"({len(windows)} windows of {options.rollout_steps} step(s)), validating on "
        f"{val_data.num_sequences}; {options.epochs} epochs of {steps_per_epoch} steps, "
        f"{sum(p.numel() for p in parameters)} parameters, device {dev}"
    )
    model.train()

    def train_epoch(epoch: int, generator: torch.Generator) -> dict[str, Any]:
        if options.steps_per_epoch:
            order = torch.randint(
                len(windows), (steps_per_epoch * options.batch_size,), generator=generator
            )
        else:
            order = torch.randperm(len(windows), generator=generator)
        losses, sizes, began = [], [], time.monotonic()
        bar = progress_bar(
            steps_per_epoch, f"epoch {epoch + 1}/{options.epochs}", progress, mininterval=0.1
        )
        for step in bar:
            set_learning_rate(optimizer, options, (epoch * steps_per_epoch + step) / total_steps)
            chunk = windows[order[step * options.batch_size : (step + 1) * options.batch_size]]
            if len(chunk) == 0:
                break
            if options.compile and len(chunk) < options.batch_size:
                break
            if len(chunk) < world.size:
                break  # a last batch too small to give every process a row
            rows = world.rows(len(chunk)) if world.active else None
            loss = train_model(
                train_data,
                chunk,
                options.rollout_steps,
                generator if options.augment else None,
                dev,
                options.loss,
                rows=rows,
                amp=options.amp,
                detach_every=options.detach_every,
            )
            if not torch.isfinite(loss):
                raise FloatingPointError(f"training loss is {loss.item()} at epoch {epoch + 1}")
            optimizer.zero_grad(set_to_none=True)
            if world.active:
                (loss * world.share(len(rows), len(chunk))).backward()
            else:
                loss.backward()
            if options.grad_clip > 0:
                torch.nn.utils.clip_grad_norm_(parameters, options.grad_clip)
            optimizer.step()
            losses.append(loss.item())
            sizes.append(len(chunk))
            if step % 20 == 0:
                bar.set_postfix(loss=f"{np.mean(losses[-20:]):.4f}")
        if world.active:  # each step's loss over its whole batch, from the processes' parts
            parts = [v * len(world.rows(n)) for v, n in zip(losses, sizes, strict=True)]
            losses = [total / size for total, size in zip(world.sum(parts), sizes, strict=True)]
        metrics = {"train_loss": float(np.mean(losses)), "epoch_s": time.monotonic() - began}
        if world.main:
            metrics.update(validate(model, val_data, options, dev))
        return metrics

    def describe(metrics: dict[str, Any]) -> str:
        return (
            f"epoch {metrics['epoch']}/{options.epochs}: {options.loss} loss "
            f"{metrics['train_loss']:.4f} {LOSS_UNITS[options.loss]}, "
            "validation 1-step average deviation "
            f"{1000 * metrics['val_one_step_avg_dev_m']:.2f} mm "
            f"({metrics['epoch_s']:.0f} s)"
        )

    data_record = {
        "path": str(data_path),
        "train_sequences": train_data.num_sequences,
        "validation_sequences": val_data.num_sequences,
        "init": str(init_path) if init_path else None,
    }
    history = run.fit(
        train_epoch,
        describe,
        lambda history, path: plot_history(
            history, path, f"{model_config['model']}: {out_path.name}"
        ),
        lambda: {"data": data_record},
    )
    return history[-1] if history else {}
