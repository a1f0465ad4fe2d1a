"""The finetuning objective (paper Algorithm 1): the image loss of each prediction, the
curriculum's relaxed threshold and the temporal consistency term, per batch."""

from __future__ import annotations

import math

import torch

from rope_learning.finetuning.data import to_pixels
from rope_learning.finetuning.options import FinetuneOptions
from rope_learning.image_loss.loss import ImageLossOptions, image_loss
from rope_learning.image_loss.refiner import RefinerOptions, chain_regularizer
from rope_learning.perception.chains import orient_like
from rope_learning.perception.inference import predict
from rope_learning.perception.model import PerceptionNet


def per_image_loss(
    images: torch.Tensor, points: torch.Tensor, options: FinetuneOptions
) -> torch.Tensor:
    """L_i (B,) for uint8 images (B, 224, 224, 3) and normalised points (B, 65, 2), differentiable
    with respect to the points: (image loss + chain regulariser) / rendered rope mass."""
    px = to_pixels(points)
    loss_options = ImageLossOptions(
        kind=options.loss,
        sigma_px=options.sigma_px,
        radius_sigmas=4.0,
        clip_occlusion=options.clip_occlusion,
    )
    total = image_loss(images, px, loss_options) + chain_regularizer(px, RefinerOptions())
    length = (px[:, 1:] - px[:, :-1]).norm(dim=-1).sum(1).detach().clamp(min=1.0)
    return total / (options.sigma_px * math.sqrt(math.pi) * length)


@torch.no_grad()
def points_losses(
    images: torch.Tensor, points: torch.Tensor, options: FinetuneOptions, batch_size: int = 48
) -> torch.Tensor:
    """L_i of given normalised points (N, 65, 2) on their images (N,), e.g. of the true states."""
    out = [
        per_image_loss(images[i : i + batch_size], points[i : i + batch_size], options)
        for i in range(0, len(images), batch_size)
    ]
    return torch.cat(out) if out else torch.empty(0)


def image_losses(
    model: PerceptionNet, images: torch.Tensor, options: FinetuneOptions, batch_size: int = 48
) -> torch.Tensor:
    """L_i of the model's predictions (eval mode) for every image (N,)."""
    return points_losses(images, predict(model, images, batch_size), options, batch_size)


def relaxed(threshold: float, factor: float) -> float:
    """The threshold one relaxation later: towards admitting more samples."""
    return threshold * factor if threshold < 0 else threshold / factor


def batch_objective(
    losses: torch.Tensor,
    points_px: torch.Tensor,
    units: list[tuple[int, ...]],
    threshold: float,
    options: FinetuneOptions,
) -> tuple[torch.Tensor | None, dict[str, float]]:
    """The batch's loss under Algorithm 1 and its counts. ``losses`` (B,) and ``points_px``
    (B, 65, 2) follow the frames of ``units`` (indices into the batch) in order. Returns
    (loss or None when nothing contributes, {"effective", "below", "temporal", "loss_sum",
    "terms"}: the loss is the mean of "terms" terms)."""
    terms: list[torch.Tensor] = []
    values = losses.detach().tolist()
    below_count = temporal_count = 0
    below_loss_sum = 0.0
    for unit in units:
        if options.mode == "image_loss":
            chosen = list(unit)
        else:
            chosen = [i for i in unit if values[i] < threshold]
        for i in chosen:
            terms.append(losses[i])
            below_count += 1
            below_loss_sum += values[i]
        if options.mode == "curriculum_temporal" and len(unit) == 2 and len(chosen) == 1:
            better = chosen[0]
            worse = unit[1] if better == unit[0] else unit[0]
            target = orient_like(points_px[worse : worse + 1], points_px[better : better + 1])
            distance2 = (points_px[worse] - target[0].detach()).pow(2).sum(-1).mean()
            terms.append(options.temporal_weight * distance2)
            temporal_count += 1
    counts = {
        "effective": below_count + temporal_count,
        "below": below_count,
        "temporal": temporal_count,
        "loss_sum": below_loss_sum,
        "terms": len(terms),
    }
    if not terms:
        return None, counts
    return torch.stack(terms).mean(), counts
