"""Rope chains as the perception networks see them: subsampling, arc-length interpolation,
and the direction-agnostic distances between a prediction and the truth (a rope has no preferred
end)."""

from __future__ import annotations

import torch


def subsample(points: torch.Tensor, count: int) -> torch.Tensor:
    """Every k-th point of a chain (B, 65, 2) so that ``count`` points remain (9, 17, 33, 65)."""
    step = (points.shape[1] - 1) // (count - 1)
    if step * (count - 1) != points.shape[1] - 1:
        raise ValueError(f"{points.shape[1]} points cannot be subsampled to {count}")
    return points[:, ::step]


def interpolate_chain(chain: torch.Tensor, count: int = 65) -> torch.Tensor:
    """A chain (B, n, 2) linearly interpolated to ``count`` points evenly along its segments
    (``count`` = (n - 1) k + 1 keeps every point and puts k - 1 more on each segment)."""
    n = chain.shape[1]
    position = torch.linspace(0, n - 1, count)
    low = position.floor().long().clamp(max=n - 2)
    weight = (position - low)[None, :, None]
    return chain[:, low] * (1 - weight) + chain[:, low + 1] * weight


def direction_agnostic_sq(predicted: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Per sample, the mean squared point distance under the better of the two orderings (B,)."""
    forward = ((predicted - target) ** 2).sum(-1).mean(-1)
    backward = ((predicted - target.flip(1)) ** 2).sum(-1).mean(-1)
    return torch.minimum(forward, backward)


def direction_agnostic_distance(predicted: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Per sample, the mean point distance (not squared) under the better of the two orderings
    (B,); the square root is taken of the squared distance plus 1e-12 so that a point on its
    target has a finite gradient."""

    def mean_distance(other: torch.Tensor) -> torch.Tensor:
        return (((predicted - other) ** 2).sum(-1) + 1e-12).sqrt().mean(-1)

    return torch.minimum(mean_distance(target), mean_distance(target.flip(1)))


def orient_like(predicted: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """``target`` in the ordering that fits ``predicted`` better (B, N, 2)."""
    forward = ((predicted - target) ** 2).sum(-1).mean(-1)
    backward = ((predicted - target.flip(1)) ** 2).sum(-1).mean(-1)
    return torch.where((backward < forward)[:, None, None], target.flip(1), target)
