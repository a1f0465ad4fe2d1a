"""The training curves every training tool draws beside its checkpoint: a row of panels over the
epochs, the training loss on a log scale in the first, the tool's own in the others."""

from __future__ import annotations

import pathlib
from typing import Any


def curve_figure(panels: int, size_in: tuple[float, float] = (10, 4)):
    """(figure, axes) with ``panels`` panels side by side, drawn off screen (Agg)."""
    import matplotlib  # noqa: PLC0415 (only the tools that plot need it)

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    return plt.subplots(1, panels, figsize=size_in)


def epochs_of(history: list[dict[str, Any]]) -> list[int]:
    return [h["epoch"] for h in history]


def plot_training_loss(ax, history: list[dict[str, Any]], ylabel: str) -> None:
    """The training loss per epoch, on a log scale."""
    ax.plot(epochs_of(history), [h["train_loss"] for h in history], "o-")
    ax.set_yscale("log")
    ax.set_xlabel("epoch")
    ax.set_ylabel(ylabel)


def save_curves(fig, axes, path: pathlib.Path, title: str, grid: str = "major") -> None:
    """Grids, the title, and the figure written to ``path`` (PNG) and closed."""
    import matplotlib.pyplot as plt  # noqa: PLC0415

    for ax in axes:
        ax.grid(alpha=0.3, which=grid)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
