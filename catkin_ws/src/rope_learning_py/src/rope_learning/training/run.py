"""What the training loops of this package share: options from a dict, the cosine learning rate,
and resuming a run from its own checkpoint."""

from __future__ import annotations

import dataclasses
import math
import pathlib
from collections.abc import Callable
from typing import Any, TypeVar

import torch

from rope_learning.training.checkpoints import CheckpointError, load_weights, read_checkpoint

Options = TypeVar("Options")


def options_from_dict(cls: type[Options], values: dict[str, Any], source: str) -> Options:
    """A dataclass of training options from a dict; unknown keys are refused with the known ones."""
    known = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise ValueError(f"{source}: unknown training option(s) {unknown}; known: {sorted(known)}")
    return cls(**values)


def cosine_learning_rate(start: float, final_fraction: float, progress: float) -> float:
    """``start`` decayed along half a cosine to ``final_fraction * start`` at progress 1."""
    low = final_fraction
    return start * (low + (1 - low) * 0.5 * (1 + math.cos(math.pi * progress)))


RESUME_IGNORED_OPTIONS = frozenset({"threads"})


def _results_affecting(options: dict[str, Any], ignore: frozenset[str]) -> dict[str, Any]:
    return {k: v for k, v in options.items() if k not in RESUME_IGNORED_OPTIONS | ignore}


def resume_run(
    out_path: pathlib.Path,
    kind: str,
    model_config: dict[str, Any],
    options: Any,
    model: torch.nn.Module,
    optimizer: torch.optim.Optimizer,
    total_epochs: int,
    log: Callable[[str], None],
    resume: bool = True,
    ignore: frozenset[str] = frozenset(),
) -> tuple[list[dict[str, float]], int]:
    """Loads the weights, optimizer state and history of the run that wrote ``out_path`` and
    returns (history, finished epochs); a checkpoint of another config or options (the options
    dataclass) is refused. Options that change only the speed (``RESUME_IGNORED_OPTIONS``: the CPU
    threads, and the options named in ``ignore``) may differ, and an option the checkpoint predates
    counts as having been at its default. Without ``resume``, or with no file at ``out_path``, a
    fresh start: ([], 0)."""
    if not (resume and out_path.exists()):
        return [], 0
    defaults = dataclasses.asdict(type(options)())
    options = dataclasses.asdict(options)
    payload = read_checkpoint(out_path, kind)
    saved_options = payload.get("options")
    if saved_options is not None:
        saved_options = _results_affecting({**defaults, **saved_options}, ignore)
    if payload["config"] != model_config or saved_options != _results_affecting(options, ignore):
        raise CheckpointError(
            f"checkpoint {out_path} was made with config {payload['config']} and options "
            f"{payload.get('options')}; this run has {model_config} and {options}: "
            "remove the file or pass another --out"
        )
    load_weights(out_path, model, payload["state_dict"])
    optimizer.load_state_dict(payload["optimizer"])
    start_epoch = int(payload["epoch"])
    log(f"resuming {out_path} after epoch {start_epoch} of {total_epochs}")
    return list(payload.get("history", [])), start_epoch
