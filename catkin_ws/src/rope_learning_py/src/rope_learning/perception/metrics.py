"""The perception errors: Table I's RMS of the point errors, the curve errors that do not
depend on where along the rope the points lie, and the errors by how often the rope crosses
itself."""

from __future__ import annotations

from typing import Any

import torch

from rope_learning.image_loss.loss import segment_distance2
from rope_learning.perception.chains import interpolate_chain, orient_like


def point_errors_m(
    predicted: torch.Tensor, truth: torch.Tensor, workspace_m: float
) -> torch.Tensor:
    """Per image and point, the error in metres under the better ordering (N, 65)."""
    truth = orient_like(predicted, truth)
    return (predicted - truth).norm(dim=-1) * (workspace_m / 2.0)


def perception_metrics(
    predicted: torch.Tensor, truth: torch.Tensor, workspace_m: float
) -> dict[str, float]:
    return error_metrics(point_errors_m(predicted, truth, workspace_m))


def error_metrics(errors: torch.Tensor) -> dict[str, float]:
    """Table I's metrics of point errors (N, 65) in metres: the RMS, the mean and the maximum
    deviation (each per image, averaged over the images)."""
    return {
        "rms_m": float(errors.pow(2).mean().sqrt()),
        "mean_dev_m": float(errors.mean(1).mean()),
        "max_dev_m": float(errors.max(1).values.mean()),
        "images": len(errors),
    }


def curve_errors_m(
    predicted: torch.Tensor,
    truth: torch.Tensor,
    workspace_m: float,
    samples_per_segment: int = 8,
    chunk: int = 64,
) -> dict[str, torch.Tensor]:
    """Errors that do not depend on where along the rope the points lie, per image (N,), for
    chains (N, K, 2) in normalised coordinates: ``off_rope_m``, the mean distance from the
    predicted chain to the true one (how far the prediction lies off the rope); ``missed_m``, the
    mean distance from the true chain to the predicted one (how much of the rope it leaves out);
    both in metres, each curve sampled ``samples_per_segment`` times per segment and measured to
    the other's polyline; and ``length_ratio``, the predicted chain's length over the true one's.
    A chain on the rope with its points slid along it scores 0 and 0 where the point RMS does not;
    one on half the rope scores 0 off the rope and a length ratio of 0.5."""
    if predicted.shape != truth.shape or predicted.dim() != 3 or predicted.shape[-1] != 2:
        raise ValueError(
            f"chains have shapes {tuple(predicted.shape)} and {tuple(truth.shape)}, "
            "expected the same (N, K >= 2, 2)"
        )
    count = (predicted.shape[1] - 1) * samples_per_segment + 1

    def to_polyline(points, chain):
        d2 = segment_distance2(points[:, :, None], chain[:, None, :-1], chain[:, None, 1:])
        return d2.amin(2).clamp(min=0.0).sqrt().mean(1)

    off, missed = [], []
    for first in range(0, len(predicted), chunk):
        p, q = predicted[first : first + chunk], truth[first : first + chunk].to(predicted.dtype)
        off.append(to_polyline(interpolate_chain(p, count), q))
        missed.append(to_polyline(interpolate_chain(q, count), p))
    scale = workspace_m / 2.0

    def length(chain):
        return (chain[:, 1:] - chain[:, :-1]).norm(dim=-1).sum(1)

    return {
        "off_rope_m": torch.cat(off) * scale,
        "missed_m": torch.cat(missed) * scale,
        "length_ratio": length(predicted) / length(truth.to(predicted.dtype)).clamp(min=1e-12),
    }


def curve_metrics(
    predicted: torch.Tensor, truth: torch.Tensor, workspace_m: float
) -> dict[str, float]:
    """``curve_errors_m`` over the images: the mean distances off the rope and of the rope
    missed (metres) and the median length ratio."""
    curves = curve_errors_m(predicted, truth, workspace_m)
    return {
        "off_rope_m": float(curves["off_rope_m"].mean()),
        "missed_m": float(curves["missed_m"].mean()),
        "length_ratio_median": float(curves["length_ratio"].median()),
    }


def self_crossings(chains: torch.Tensor, chunk: int = 256) -> torch.Tensor:
    """How many times each chain (N, K, 2) crosses itself (N,): the pairs of segments that are
    not neighbours and meet (a crossing exactly at a point of the chain is counted for every
    pair of segments that meet there). ``chunk`` chains at a time bound the memory."""
    if len(chains) > chunk:
        return torch.cat(
            [self_crossings(chains[i : i + chunk], chunk) for i in range(0, len(chains), chunk)]
        )
    a, b = chains[:, :-1], chains[:, 1:]
    e = b - a  # (N, S, 2)

    def cross(u, v):
        return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]

    # Segment i against segment j: a_i + t e_i = a_j + u e_j with t and u in [0, 1].
    rel = a[:, None, :, :] - a[:, :, None, :]  # a_j - a_i, (N, S_i, S_j, 2)
    denominator = cross(e[:, :, None], e[:, None, :])
    parallel = denominator.abs() < 1e-12
    safe = torch.where(parallel, torch.ones_like(denominator), denominator)
    t = cross(rel, e[:, None, :]) / safe
    u = cross(rel, e[:, :, None]) / safe
    hit = ~parallel & (t >= 0) & (t <= 1) & (u >= 0) & (u <= 1)
    count = e.shape[1]
    apart = torch.triu(torch.ones(count, count, dtype=torch.bool, device=chains.device), 2)
    return (hit & apart).sum((1, 2))


CROSSING_GROUPS = ("0", "1", "2", "3+")


def metrics_by_crossings(point_errors: torch.Tensor, truth: torch.Tensor) -> list[dict[str, Any]]:
    """Table I's metrics of point errors (N, 65) per group of images by how often the true rope
    crosses itself (0, 1, 2, 3 or more); groups without images are left out."""
    groups = self_crossings(truth).clamp(max=len(CROSSING_GROUPS) - 1)
    return [
        {"crossings": name, **error_metrics(point_errors[groups == g])}
        for g, name in enumerate(CROSSING_GROUPS)
        if bool((groups == g).any())
    ]
