"""Checkpoints as DESIGN.md defines them: one ``torch.save`` dict with the model's kind, its config,
its weights and the metrics of the run that made it, loaded with ``weights_only=True``.

A checkpoint of another kind, a config with keys the code does not know, or weights that do not fit
the model the config builds raise :class:`CheckpointError` with the file, the field and the value,
never a stack trace from ``load_state_dict``.
"""

from __future__ import annotations

import pathlib
from typing import Any

import torch

FORMAT_VERSION = 1


class CheckpointError(ValueError):
    """A checkpoint file that cannot be used; the text names the file, the field and the value."""


def save_checkpoint(
    path: str | pathlib.Path,
    kind: str,
    config: dict[str, Any],
    model: torch.nn.Module,
    metrics: dict[str, Any] | None = None,
    extra: dict[str, Any] | None = None,
) -> None:
    """Writes a checkpoint atomically (a temporary file renamed), so an interrupted write never
    leaves a truncated file where the last good one was.

    @param kind  what the weights are, e.g. "dynamics"; checked on load.
    @param extra  further plain data (optimizer state, epoch) for resuming a training run.
    """
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = {
        "format_version": FORMAT_VERSION,
        "kind": kind,
        "config": dict(config),
        "state_dict": {k: v.detach().cpu() for k, v in model.state_dict().items()},
        "metrics": dict(metrics or {}),
    }
    if extra:
        payload.update(extra)
    tmp = path.with_name(path.name + ".tmp")
    torch.save(payload, tmp)
    tmp.replace(path)


def read_checkpoint(path: str | pathlib.Path, kind: str) -> dict[str, Any]:
    """Reads a checkpoint dict and checks its format and kind."""
    path = pathlib.Path(path)
    if not path.is_file():
        raise CheckpointError(f"checkpoint {path} does not exist")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as error:  # torch raises several types for a damaged or foreign file
        raise CheckpointError(f"checkpoint {path} cannot be read: {error}") from error
    if not isinstance(payload, dict) or "config" not in payload or "state_dict" not in payload:
        raise CheckpointError(f"checkpoint {path} is not a rope_learning checkpoint")
    if payload.get("format_version") != FORMAT_VERSION:
        raise CheckpointError(
            f"checkpoint {path}: format_version is {payload.get('format_version')!r}, "
            f"expected {FORMAT_VERSION}"
        )
    if payload.get("kind") != kind:
        raise CheckpointError(
            f"checkpoint {path}: kind is {payload.get('kind')!r}, expected {kind!r}"
        )
    return payload


def load_weights(path: str | pathlib.Path, model: torch.nn.Module, state_dict: dict) -> None:
    """Loads weights into a model, turning missing, unexpected or misshapen tensors into one
    CheckpointError that names them."""
    own = model.state_dict()
    missing = sorted(set(own) - set(state_dict))
    unexpected = sorted(set(state_dict) - set(own))
    shapes = [
        f"{k} {tuple(state_dict[k].shape)} (expected {tuple(v.shape)})"
        for k, v in own.items()
        if k in state_dict and tuple(state_dict[k].shape) != tuple(v.shape)
    ]
    problems = []
    if missing:
        problems.append("missing " + ", ".join(missing))
    if unexpected:
        problems.append("unexpected " + ", ".join(unexpected))
    if shapes:
        problems.append("wrong shape " + ", ".join(shapes))
    if problems:
        raise CheckpointError(
            f"checkpoint {path}: its weights do not fit the model its config builds: "
            + "; ".join(problems)
        )
    model.load_state_dict(state_dict)


def load_init_weights(
    path: str | pathlib.Path,
    kind: str,
    model: torch.nn.Module,
    model_config: dict[str, Any],
    normalise=lambda config: config,
) -> None:
    """Starts ``model`` from the weights of the checkpoint at ``path`` (a training tool's
    ``--init``); a checkpoint of another config (compared after ``normalise``) is a
    CheckpointError naming both."""
    source = read_checkpoint(path, kind)
    if normalise(source["config"]) != normalise(model_config):
        raise CheckpointError(
            f"--init checkpoint {path} has config {source['config']}, this run has "
            f"{model_config}: it needs the same network"
        )
    load_weights(path, model, source["state_dict"])


def export_checkpoint(
    source: str | pathlib.Path,
    target: str | pathlib.Path,
    kind: str,
    config_updates: dict[str, Any] | None = None,
) -> int:
    """Writes ``target``: the checkpoint ``source`` without what only resuming needs (the
    optimizer state), for shipping under models/; ``config_updates`` replace keys of its config
    that do not change the weights (the caller checks that). Returns the bytes written."""
    payload = read_checkpoint(source, kind)
    payload.pop("optimizer", None)
    if config_updates:
        payload["config"] = {**payload["config"], **config_updates}
    target = pathlib.Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = target.with_name(target.name + ".tmp")
    torch.save(payload, tmp)
    tmp.replace(target)
    return target.stat().st_size
