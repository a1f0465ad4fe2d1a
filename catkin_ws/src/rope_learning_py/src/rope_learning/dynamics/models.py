"""Builds any dynamics model from its config dict, and saves and loads dynamics checkpoints.

Config dicts have a ``model`` key (``bilstm``, ``mlp``, ``chain_graph``, ``identity``) and that
model's fields (see each config dataclass); ``preset`` names the bi-LSTM's presets.
"""

from __future__ import annotations

import dataclasses
import pathlib
from typing import Any

import torch

from rope_learning.dynamics.baselines import (
    ChainGraphConfig,
    ChainGraphDynamics,
    IdentityConfig,
    IdentityDynamics,
    MLPConfig,
    MLPDynamics,
)
from rope_learning.dynamics.bilstm import PRESETS, BiLSTMConfig, BiLSTMDynamics
from rope_learning.training.checkpoints import CheckpointError, load_weights, read_checkpoint

CHECKPOINT_KIND = "dynamics"

_MODELS = {
    "bilstm": (BiLSTMConfig, BiLSTMDynamics),
    "mlp": (MLPConfig, MLPDynamics),
    "chain_graph": (ChainGraphConfig, ChainGraphDynamics),
    "identity": (IdentityConfig, lambda config: IdentityDynamics()),
}


def model_names() -> list[str]:
    return sorted(_MODELS)


def dynamics_config(model: str, preset: str | None = None, **overrides: Any) -> dict[str, Any]:
    """A full config dict for ``model`` from its defaults, a bi-LSTM preset and overrides."""
    if model not in _MODELS:
        raise ValueError(f"model is {model!r}, expected one of {model_names()}")
    config_type = _MODELS[model][0]
    if preset is not None:
        if model != "bilstm":
            raise ValueError(f"preset is {preset!r}, but only the bilstm model has presets")
        if preset not in PRESETS:
            raise ValueError(f"preset is {preset!r}, expected one of {sorted(PRESETS)}")
        base = PRESETS[preset]
    else:
        base = config_type()
    merged = {**base.to_dict(), **{k: v for k, v in overrides.items() if v is not None}}
    return config_from_dict(merged).to_dict()


def config_from_dict(config: dict[str, Any], source: str = "config"):
    """The typed config of a config dict; unknown models and fields raise ValueError naming them."""
    model = config.get("model")
    if model not in _MODELS:
        raise ValueError(f"{source}: model is {model!r}, expected one of {model_names()}")
    config_type = _MODELS[model][0]
    fields = {f.name: f for f in dataclasses.fields(config_type)}
    values = {k: v for k, v in config.items() if k != "model"}
    unknown = sorted(set(values) - set(fields))
    if unknown:
        raise ValueError(
            f"{source}: unknown field(s) {unknown} for model {model!r}; known: {sorted(fields)}"
        )
    if "hidden" in values and isinstance(values["hidden"], list):
        values["hidden"] = tuple(values["hidden"])
    return config_type(**values)


def build_dynamics_model(config: dict[str, Any]) -> torch.nn.Module:
    typed = config_from_dict(config)
    return _MODELS[config["model"]][1](typed)


def load_dynamics(path: str | pathlib.Path) -> tuple[torch.nn.Module, dict[str, Any]]:
    """Loads a dynamics checkpoint: (model in eval mode on the CPU, the checkpoint dict)."""
    payload = read_checkpoint(path, CHECKPOINT_KIND)
    try:
        model = build_dynamics_model(payload["config"])
    except (ValueError, TypeError) as error:
        raise CheckpointError(f"checkpoint {path}: {error}") from error
    load_weights(path, model, payload["state_dict"])
    model.eval()
    return model, payload
