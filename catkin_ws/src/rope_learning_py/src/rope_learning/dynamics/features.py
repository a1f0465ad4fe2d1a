"""The per-node inputs every dynamics model sees, and the way back to metres (paper Sec. III-C).

For node i: x_i = (p_i, a_i, f_i) with p_i the position relative to the rope's centroid divided by
``position_scale_m``, a_i the action's displacement divided by ``action_scale_m`` at the grasped
node and zero elsewhere, and f_i = 1(|a_i| > 0). With ``local`` features, p_i also carries the
node's local shape, from the vectors n-, n+ to its two neighbours (zero past an end), divided by
``action_scale_m``: the curvature vector k_i = n- + n+ and the tangent's outer product t t^T with
t = (n+ - n-) / 2 (three numbers). Both are unchanged when the rope is read from the other end, so
a model with tied passes stays exactly symmetric.

A model predicts each node's displacement in units of ``action_scale_m``; the next state is the
current one plus that displacement, its length capped at ``max_step_m`` (no node of the simulated
ropes moves more than 8.3 cm in one action; the cap keeps a model that an open-loop rollout has
led off its training states from blowing up). Positions enter only relative to the centroid or to
neighbours, so every model is translation-equivariant by construction.
"""

from __future__ import annotations

import math

import torch

NUM_NODES = 65
NODE_FEATURES = 5  # p (2), a (2), f (1)
LOCAL_FEATURES = 5  # k (2), t t^T (3)


def feature_count(local: bool) -> int:
    return NODE_FEATURES + (LOCAL_FEATURES if local else 0)


def local_shape(points: torch.Tensor, scale_m: float) -> torch.Tensor:
    """(B, N, 5): curvature vector and tangent outer product (xx, yy, xy) of each node, scaled."""
    zero = torch.zeros_like(points[:, :1])
    to_prev = torch.cat([zero, points[:, :-1] - points[:, 1:]], 1) / scale_m
    to_next = torch.cat([points[:, 1:] - points[:, :-1], zero], 1) / scale_m
    curvature = to_prev + to_next
    t = 0.5 * (to_next - to_prev)
    outer = torch.stack([t[..., 0] ** 2, t[..., 1] ** 2, t[..., 0] * t[..., 1]], -1)
    return torch.cat([curvature, outer], -1)


def node_features(
    points: torch.Tensor,
    grasp_node: torch.Tensor,
    displacement_m: torch.Tensor,
    position_scale_m: float,
    action_scale_m: float,
    local: bool = False,
) -> torch.Tensor:
    """Builds x (B, 65, F) from points (B, 65, 2) metres, grasp_node (B,) int and
    displacement_m (B, 2) metres; F = feature_count(local), in the order p, a, f[, k, t t^T]."""
    batch, nodes, _ = points.shape
    relative = (points - points.mean(dim=1, keepdim=True)) / position_scale_m
    action = torch.zeros_like(points)
    rows = torch.arange(batch, device=points.device)
    action[rows, grasp_node] = displacement_m.to(points.dtype) / action_scale_m
    moved = (displacement_m.norm(dim=-1) > 0).to(points.dtype)
    flag = torch.zeros(batch, nodes, 1, dtype=points.dtype, device=points.device)
    flag[rows, grasp_node, 0] = moved
    parts = [relative, action, flag]
    if local:
        parts.append(local_shape(points, action_scale_m))
    return torch.cat(parts, dim=-1)


def features_for(config, points, grasp_node, displacement_m) -> torch.Tensor:
    """node_features with a model config's scales and feature choice (position_scale_m,
    action_scale_m, local_features)."""
    return node_features(
        points,
        grasp_node,
        displacement_m,
        config.position_scale_m,
        config.action_scale_m,
        config.local_features,
    )


def step_from_displacement(
    points: torch.Tensor, y: torch.Tensor, action_scale_m: float, max_step_m: float
) -> torch.Tensor:
    """The next points from a model's output y (B, N, 2) in units of action_scale_m, each node's
    step capped at max_step_m."""
    step = action_scale_m * y
    length = step.norm(dim=-1, keepdim=True)
    return points + step * (max_step_m / length.clamp(min=max_step_m))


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
