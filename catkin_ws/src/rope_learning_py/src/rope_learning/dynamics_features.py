"""The per-node inputs every dynamics model sees, and the way back to metres (paper Sec. III-C).

For node i: x_i = (p_i, a_i, f_i) with p_i the position relative to the rope's centroid divided by
``position_scale_m``, a_i the action's displacement divided by ``action_scale_m`` at the grasped
node and zero elsewhere, and f_i = 1(|a_i| > 0). A model predicts each node's displacement in units
of ``action_scale_m``; the next state is the current one plus that displacement. Positions enter
only relative to the centroid, so every model is translation-equivariant by construction.
"""

from __future__ import annotations

import math

import torch

NUM_NODES = 65
NODE_FEATURES = 5  # p (2), a (2), f (1)


def node_features(
    points: torch.Tensor,
    grasp_node: torch.Tensor,
    displacement_m: torch.Tensor,
    position_scale_m: float,
    action_scale_m: float,
) -> torch.Tensor:
    """Builds x (B, 65, 5) from points (B, 65, 2) metres, grasp_node (B,) int and
    displacement_m (B, 2) metres."""
    batch, nodes, _ = points.shape
    relative = (points - points.mean(dim=1, keepdim=True)) / position_scale_m
    action = torch.zeros_like(points)
    rows = torch.arange(batch, device=points.device)
    action[rows, grasp_node] = displacement_m.to(points.dtype) / action_scale_m
    moved = (displacement_m.norm(dim=-1) > 0).to(points.dtype)
    flag = torch.zeros(batch, nodes, 1, dtype=points.dtype, device=points.device)
    flag[rows, grasp_node, 0] = moved
    return torch.cat([relative, action, flag], dim=-1)


def random_planar_transform(batch: int, generator: torch.Generator, mirror: bool = True):
    """Random rotations about the origin (and reflections when ``mirror``), (B, 2, 2).

    The simulated table is isotropic and unbounded for the rope, so rotating or mirroring a state,
    its action and its next state together keeps the label right (training augmentation)."""
    angle = torch.rand(batch, generator=generator) * (2 * math.pi)
    c, s = torch.cos(angle), torch.sin(angle)
    rotation = torch.stack([torch.stack([c, -s], -1), torch.stack([s, c], -1)], -2)
    if mirror:
        flip = torch.where(torch.rand(batch, generator=generator) < 0.5, -1.0, 1.0)
        rotation = rotation * torch.stack([torch.ones(batch), flip], -1)[:, None, :]
    return rotation


def apply_planar_transform(transform: torch.Tensor, vectors: torch.Tensor) -> torch.Tensor:
    """Applies (B, 2, 2) to vectors (B, ..., 2)."""
    shape = vectors.shape
    flat = vectors.reshape(shape[0], -1, 2)
    return (flat @ transform.transpose(1, 2).to(vectors.dtype)).reshape(shape)
