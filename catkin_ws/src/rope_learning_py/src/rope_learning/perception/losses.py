"""The perception networks' training losses (paper Sec. III-A): the point losses of every
level, the dense auxiliary targets, and the perturbed coarse chains that train the refinement
levels from a chain near the truth."""

from __future__ import annotations

from collections.abc import Callable

import torch
from torch.nn import functional as F  # noqa: N812 (torch's own spelling)

from rope_learning.perception.chains import (
    direction_agnostic_distance,
    direction_agnostic_sq,
    subsample,
)
from rope_learning.perception.model import COARSE_POINTS, _coordinates


def dense_targets(points: torch.Tensor, height: int, width: int) -> tuple[torch.Tensor, ...]:
    """For a grid of ``height`` x ``width`` cells over the image and chains (B, N, 2): whether
    the chain passes within half a cell side of each cell's centre (B, H, W) and, for the nearest
    point of the chain, its place along the rope folded at the middle, |2 s - 1| with s in [0, 1]
    the arc parameter by segment count (0 at the middle, 1 at either end: the same for both
    orderings)."""
    batch, n, _ = points.shape
    grid = torch.empty(1, 1, height, width, dtype=points.dtype, device=points.device)
    cells = _coordinates(grid)[0].permute(1, 2, 0).reshape(1, -1, 1, 2)
    start, along = points[:, None, :-1], (points[:, 1:] - points[:, :-1])[:, None]
    t = ((cells - start) * along).sum(-1) / (along**2).sum(-1).clamp_min(1e-12)
    t = t.clamp(0.0, 1.0)
    d2 = ((start + t[..., None] * along - cells) ** 2).sum(-1)  # (B, cells, segments)
    nearest_d2, segment = d2.min(-1)
    s = (segment + t.gather(-1, segment[..., None])[..., 0]) / (n - 1)
    half_side = min(1.0 / height, 1.0 / width)
    inside = (nearest_d2 < half_side**2).reshape(batch, height, width)
    return inside, (2 * s - 1).abs().reshape(batch, height, width)


def aux_loss(
    maps: torch.Tensor,
    points: torch.Tensor,
    batch_sum: Callable[[torch.Tensor], torch.Tensor] | None = None,
) -> torch.Tensor:
    """The auxiliary head's loss for its maps (B, 2, H, W) and the true chains (B, N, 2): binary
    cross-entropy of channel 0 against the rope's cells, plus the mean absolute error of
    sigmoid(channel 1) against the folded place along the rope on those cells (a mean over the
    whole batch's cells: ``batch_sum`` as in dense.trace_loss)."""
    with torch.no_grad():
        inside, place = dense_targets(points, maps.shape[-2], maps.shape[-1])
    inside_f = inside.to(maps.dtype)
    mask_loss = F.binary_cross_entropy_with_logits(maps[:, 0], inside_f)
    place_error = (torch.sigmoid(maps[:, 1]) - place).abs() * inside_f
    cells = inside_f.sum()
    if batch_sum is not None:
        totals = batch_sum(torch.stack([cells.detach(), cells.new_tensor(len(maps))]))
        cells = totals[0] / totals[1] * len(maps)
    return mask_loss + place_error.sum() / cells.clamp_min(1.0)


POINT_LOSSES = {"squared": direction_agnostic_sq, "distance": direction_agnostic_distance}


def levels_loss(
    levels: list[torch.Tensor],
    target: torch.Tensor,
    coarse_weight: float = 1.0,
    point_loss: str = "squared",
) -> torch.Tensor:
    """Mean over levels and samples of the direction-agnostic mean squared point error (or, with
    ``point_loss="distance"``, mean point distance); with ``coarse_weight`` the first level counts
    that many times a finer one (a weighted mean)."""
    if point_loss not in POINT_LOSSES:
        raise ValueError(f"point_loss is {point_loss!r}, expected one of {sorted(POINT_LOSSES)}")
    per_sample = POINT_LOSSES[point_loss]
    total, weights = 0.0, 0.0
    for i, points in enumerate(levels):
        weight = coarse_weight if i == 0 else 1.0
        sq = per_sample(points, subsample(target, points.shape[1])).mean()
        total, weights = total + weight * sq, weights + weight
    return total / weights


def perturbed_coarse(
    points: torch.Tensor, sigma: float, generator: torch.Generator | None = None
) -> torch.Tensor:
    """The true chain (B, 65, 2) subsampled to the coarse 9 points and moved the way a
    prediction is off: per sample an error scale drawn uniformly in [0, ``sigma``], half of its
    variance a shift of the whole chain and half independent per point (normalised units). For
    training the refinement steps on coarse chains other than the coarse head's own, and for
    measuring the tracking mode."""
    coarse = subsample(points, COARSE_POINTS)
    batch = len(points)
    scale = sigma * torch.rand(batch, 1, 1, generator=generator) / 2**0.5
    shift = torch.randn(batch, 1, 2, generator=generator)
    jitter = torch.randn(batch, COARSE_POINTS, 2, generator=generator)
    return coarse + (scale * (shift + jitter)).to(points)
