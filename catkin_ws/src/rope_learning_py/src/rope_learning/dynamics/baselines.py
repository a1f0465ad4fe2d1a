"""Baselines for the learned rope dynamics, on the same inputs as the bi-LSTM
(:mod:`rope_learning.dynamics.features`) and with the same output (each node's displacement).

- :class:`IdentityDynamics`: nothing moves.
- :class:`MLPDynamics`: a multilayer perceptron on the flattened state and action.
- :class:`ChainGraphDynamics`: a graph network whose edges join neighbouring nodes, with a fixed
  number of message-passing rounds (the paper found such a model less effective than the bi-LSTM:
  in R rounds a node hears only from the R nodes on either side).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
from torch import nn

from rope_learning.dynamics.features import (
    NUM_NODES,
    feature_count,
    features_for,
    step_from_displacement,
)


class IdentityDynamics(nn.Module):
    """The rope stays where it is."""

    def __init__(self) -> None:
        super().__init__()
        self.config = IdentityConfig()

    def forward(self, points, grasp_node, displacement_m):
        return points.clone()


@dataclass(frozen=True)
class IdentityConfig:
    def to_dict(self) -> dict:
        return {"model": "identity"}


@dataclass(frozen=True)
class MLPConfig:
    hidden: tuple[int, ...] = (512, 512)
    position_scale_m: float = 0.25
    action_scale_m: float = 0.02
    local_features: bool = True
    max_step_m: float = 0.1

    def to_dict(self) -> dict:
        return {"model": "mlp", **asdict(self), "hidden": list(self.hidden)}


def _mlp(sizes: list[int]) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


class MLPDynamics(nn.Module):
    """All 65 nodes' inputs flattened into one vector, all 65 displacements out."""

    def __init__(self, config: MLPConfig | None = None) -> None:
        super().__init__()
        config = config or MLPConfig()
        self.config = config
        self.net = _mlp(
            [NUM_NODES * feature_count(config.local_features), *config.hidden, NUM_NODES * 2]
        )

    def forward(self, points, grasp_node, displacement_m):
        cfg = self.config
        x = features_for(cfg, points, grasp_node, displacement_m)
        y = self.net(x.reshape(x.shape[0], -1)).reshape(points.shape)
        return step_from_displacement(points, y, cfg.action_scale_m, cfg.max_step_m)


@dataclass(frozen=True)
class ChainGraphConfig:
    hidden: int = 32
    rounds: int = 8
    position_scale_m: float = 0.25
    action_scale_m: float = 0.02
    local_features: bool = True
    max_step_m: float = 0.1

    def to_dict(self) -> dict:
        return {"model": "chain_graph", **asdict(self)}


class ChainGraphDynamics(nn.Module):
    """Encode each node, then ``rounds`` rounds of messages along the chain's edges (one edge
    network shared by all rounds, messages from both neighbours summed, residual node updates),
    then decode each node's displacement."""

    def __init__(self, config: ChainGraphConfig | None = None) -> None:
        super().__init__()
        config = config or ChainGraphConfig()
        self.config = config
        h = config.hidden
        self.encoder = _mlp([feature_count(config.local_features), h, h])
        self.edge = _mlp([2 * h + 2, h, h])
        self.update = _mlp([2 * h, h, h])
        self.decoder = _mlp([h, h, 2])

    def forward(self, points, grasp_node, displacement_m):
        cfg = self.config
        x = features_for(cfg, points, grasp_node, displacement_m)
        h = self.encoder(x)
        p = x[..., :2]
        # Directed edges i -> i+1 and i+1 -> i, with the relative position of the sender.
        for _ in range(cfg.rounds):
            to_next = self.edge(torch.cat([h[:, 1:], h[:, :-1], p[:, :-1] - p[:, 1:]], -1))
            to_prev = self.edge(torch.cat([h[:, :-1], h[:, 1:], p[:, 1:] - p[:, :-1]], -1))
            messages = torch.zeros_like(h)
            messages[:, 1:] = messages[:, 1:] + to_next
            messages[:, :-1] = messages[:, :-1] + to_prev
            h = h + self.update(torch.cat([h, messages], -1))
        return step_from_displacement(points, self.decoder(h), cfg.action_scale_m, cfg.max_step_m)
