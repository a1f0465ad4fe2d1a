"""The one epoch loop of every training tool: resume from the run's own checkpoint, seed each
epoch, train it, log it, rewrite the checkpoint and the curves after it.

    run = FitRun(out_path, "perception", model_config, options, model, optimizer, log)
    history = run.fit(train_epoch, describe, plot, checkpoint_extra)

``train_epoch(epoch, generator)`` trains one epoch and returns its metrics (with ``epoch_s``, the
seconds the tool counts as the epoch's); ``describe(metrics)`` is the epoch's log line;
``plot(history, path)`` draws the curves to the .png beside the checkpoint; ``checkpoint_extra()``
is what the checkpoint stores beside the weights, the optimizer state and the history."""

from __future__ import annotations

import dataclasses
import pathlib
from collections.abc import Callable
from typing import Any

import torch
from tqdm import tqdm

from rope_learning.training import distributed
from rope_learning.training.checkpoints import save_checkpoint
from rope_learning.training.distributed import World
from rope_learning.training.run import cosine_learning_rate, resume_run

Metrics = dict[str, Any]


def epoch_generator(seed: int, epoch: int) -> torch.Generator:
    """Epoch ``epoch``'s (0-based) generator in a run of ``seed``; a resume gets the same one."""
    return torch.Generator().manual_seed(seed * 1000 + epoch)


def set_learning_rate(optimizer: torch.optim.Optimizer, options: Any, progress: float) -> None:
    """The cosine schedule of ``options.learning_rate`` down to
    ``options.final_learning_rate_fraction`` of it, at ``progress`` in [0, 1]."""
    rate = cosine_learning_rate(
        options.learning_rate, options.final_learning_rate_fraction, progress
    )
    for group in optimizer.param_groups:
        group["lr"] = rate


def progress_bar(steps: int, label: str, show: bool, mininterval: float = 5.0) -> tqdm:
    """The per-epoch progress bar of the steps (gone when the epoch ends)."""
    return tqdm(range(steps), desc=label, disable=not show, leave=False, mininterval=mininterval)


class FitRun:
    """One training run writing ``out_path`` for ``options.epochs`` epochs: ``history`` and
    ``start_epoch`` say where a resumed run left off (before ``fit``), so that a tool can restore
    its own state from the history. Under several processes (``world``, by default
    :func:`distributed.current`) every rank resumes from the checkpoint and runs the epochs; rank 0
    alone logs them and writes the checkpoint and the curves."""

    def __init__(
        self,
        out_path: str | pathlib.Path,
        kind: str,
        model_config: dict[str, Any],
        options: Any,
        model: torch.nn.Module,
        optimizer: torch.optim.Optimizer,
        log: Callable[[str], None] = print,
        resume: bool = True,
        ignore: frozenset[str] = frozenset(),
        world: World | None = None,
    ) -> None:
        self.world = world or distributed.current()
        self.out_path = pathlib.Path(out_path)
        self.kind = kind
        self.model_config = model_config
        self.options = options
        self.model = model
        self.optimizer = optimizer
        self.total_epochs = int(options.epochs)
        self.log = self.world.log(log)
        self.history, self.start_epoch = resume_run(
            self.out_path,
            kind,
            model_config,
            options,
            model,
            optimizer,
            self.total_epochs,
            self.log,
            resume=resume,
            ignore=ignore,
        )

    def fit(
        self,
        train_epoch: Callable[[int, torch.Generator], Metrics],
        describe: Callable[[Metrics], str],
        plot: Callable[[list[Metrics], pathlib.Path], None],
        checkpoint_extra: Callable[[], dict[str, Any]],
        checkpoint_metrics: Callable[[Metrics], Metrics] = lambda metrics: metrics,
    ) -> list[Metrics]:
        """Runs the epochs after ``start_epoch``; returns the whole history."""
        options_dict = dataclasses.asdict(self.options)
        for epoch in range(self.start_epoch, self.total_epochs):
            generator = epoch_generator(self.options.seed, epoch)
            metrics = {"epoch": epoch + 1, **train_epoch(epoch, generator)}
            self.history.append(metrics)
            if not self.world.main:
                continue  # rank 0 alone logs and writes the run's files
            self.log(describe(metrics))
            save_checkpoint(
                self.out_path,
                self.kind,
                self.model_config,
                self.model,
                checkpoint_metrics(metrics),
                extra={
                    "options": options_dict,
                    "optimizer": self.optimizer.state_dict(),
                    "history": self.history,
                    "epoch": epoch + 1,
                    **checkpoint_extra(),
                },
            )
            plot(self.history, self.out_path.with_suffix(".png"))
        return self.history
