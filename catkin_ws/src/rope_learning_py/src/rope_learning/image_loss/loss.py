"""The self-supervised image loss in torch: the twin of rope_estimator_cpp's C++ loss.

Same definitions (see rope_estimator_cpp/README.md): the render
P(u, v) = max_j exp(-d_j(u, v)^2 / sigma^2) over the rope's segments in a band of ``radius_sigmas``
sigma around it; the two-Gaussian RGB colour model started from the render (w_1 = P) and refined by
``em_iterations`` EM rounds on the band's colours, its responsibility P_new a fixed target (no
gradient); the GMM loss sum_band -log(P P_new + (1 - P)(1 - P_new)) + log(1 - P_new) (relative to
an empty render) or the L2 loss |x - (P mu_1 + (1 - P) mu_2)|^2 - |x - mu_2|^2; and, with
``clip_occlusion``, dL/dP clipped at 0 from above (background-coloured pixels under the estimate
exert no force).

Differentiable with respect to the points (and so a network's weights), batched over images.
``image_loss`` evaluates only a window around each segment; ``image_loss_dense`` is the reference
form over all pixels times all segments.

Points are (B, N, 2) in pixels (u right, v down, pixel (i, j)'s centre at (i, j)); images are
(B, H, W, 3) float in [0, 1] (or uint8, divided by 255).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

COVARIANCE_FLOOR = 1e-4
RESPONSIBILITY_FLOOR = 1e-6


@dataclass(frozen=True)
class ImageLossOptions:
    kind: str = "gmm"  # "gmm" or "l2"
    sigma_px: float = 2.0
    radius_sigmas: float = 8.0
    clip_occlusion: bool = True
    em_iterations: int = 3
    rope_is_minority: bool = True  # after EM, the lighter cluster is the rope

    def __post_init__(self) -> None:
        if self.kind not in ("gmm", "l2"):
            raise ValueError(f"kind is '{self.kind}', expected 'gmm' or 'l2'")
        if not self.sigma_px > 0:
            raise ValueError(f"sigma_px is {self.sigma_px}, expected > 0")


class _ClipOcclusion(torch.autograd.Function):
    """Identity forward; backward keeps only dL/dP <= 0 (rope-coloured pixels attract)."""

    @staticmethod
    def forward(ctx, p):  # noqa: D102
        return p.clone()

    @staticmethod
    def backward(ctx, grad):  # noqa: D102
        return grad.clamp(max=0.0)


def _as_float_images(images: torch.Tensor) -> torch.Tensor:
    if images.dim() != 4 or images.shape[-1] != 3:
        raise ValueError(f"images have shape {tuple(images.shape)}, expected (B, H, W, 3)")
    if images.dtype == torch.uint8:
        return images.to(torch.float64) / 255.0
    return images


def segment_distance2(p: torch.Tensor, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Squared distance from points p (..., 2) to segments a-b (..., 2), broadcasting."""
    e = b - a
    len2 = (e * e).sum(-1)
    t = ((p - a) * e).sum(-1) / len2.clamp(min=1e-12)
    t = torch.where(len2 > 0, t, torch.zeros_like(t)).clamp(0.0, 1.0)
    closest = a + t.unsqueeze(-1) * e
    return ((p - closest) ** 2).sum(-1)


def _gaussian_fit(colors, weights, mask):
    """Weighted mean and covariance per image. colors (B, M, 3), weights/mask (B, M)."""
    w = weights * mask
    mass = w.sum(1)
    if bool((mass <= 1e-9).any()):
        raise ValueError("colour model: a cluster has no weight (is the rope inside the image?)")
    mean = (w.unsqueeze(-1) * colors).sum(1) / mass.unsqueeze(-1)
    centred = colors - mean.unsqueeze(1)
    cov = torch.einsum("bm,bmi,bmj->bij", w, centred, centred) / mass.view(-1, 1, 1)
    cov = cov + COVARIANCE_FLOOR * torch.eye(3, dtype=colors.dtype, device=colors.device)
    count = mask.sum(1)
    return mass / count, mean, cov


def _log_density(colors, weight, mean, cov):
    d = colors - mean.unsqueeze(1)
    inv = torch.linalg.inv(cov)
    maha = torch.einsum("bmi,bij,bmj->bm", d, inv, d)
    log_norm = torch.log(weight) - 0.5 * torch.logdet(2 * math.pi * cov)
    return log_norm.unsqueeze(1) - 0.5 * maha


def color_responsibility(colors, p, mask, em_iterations, rope_is_minority=True):
    """M step from the render, EM rounds, final E step. Returns (P_new, rope mean, bg mean),
    all without gradient. colors (B, M, 3), p and mask (B, M). With ``rope_is_minority`` the
    lighter cluster of each image is taken as the rope after EM."""
    with torch.no_grad():
        w = p
        for round_ in range(em_iterations + 1):
            rope = _gaussian_fit(colors, w, mask)
            background = _gaussian_fit(colors, 1.0 - w, mask)
            l1 = _log_density(colors, *rope)
            l2 = _log_density(colors, *background)
            responsibility = torch.sigmoid(l1 - l2)
            if round_ < em_iterations:
                w = responsibility
        if rope_is_minority:
            flip = rope[0] > background[0]  # (B,)
            if bool(flip.any()):
                rope, background = (
                    tuple(_pick(flip, b, r) for r, b in zip(rope, background, strict=True)),
                    tuple(_pick(flip, r, b) for r, b in zip(rope, background, strict=True)),
                )
                responsibility = torch.where(flip[:, None], 1.0 - responsibility, responsibility)
    color_responsibility.last_models = (rope, background)
    return responsibility, rope[1], background[1]


def _pick(flip, if_flipped, otherwise):
    """Per image (first dimension), one of two tensors of the same shape."""
    return torch.where(flip.view(-1, *([1] * (otherwise.dim() - 1))), if_flipped, otherwise)


def _apply_models(colors, models):
    """E step of given models (rope, background) per image: (P_new, rope mean, bg mean)."""
    rope, background = models
    with torch.no_grad():
        responsibility = torch.sigmoid(
            _log_density(colors, *rope) - _log_density(colors, *background)
        )
    return responsibility, rope[1], background[1]


def _pixel_loss(p, colors, mask, options: ImageLossOptions, models=None):
    """Sum over masked pixels of the chosen loss. p (B, M) differentiable, colors (B, M, 3).
    ``models``: fixed colour models (a list from ``fit_models``) instead of fitting to this p."""
    if models is None:
        p_new, mu_rope, mu_background = color_responsibility(
            colors, p.detach(), mask, options.em_iterations, options.rope_is_minority
        )
    else:
        p_new, mu_rope, mu_background = _apply_models(colors, models)
    if options.clip_occlusion:
        p = _ClipOcclusion.apply(p)
    if options.kind == "gmm":
        target = p_new.clamp(RESPONSIBILITY_FLOOR, 1.0 - RESPONSIBILITY_FLOOR)
        q = p * target + (1.0 - p) * (1.0 - target)
        per_pixel = -torch.log(q) + torch.log(1.0 - target)
    else:
        render = p.unsqueeze(-1) * mu_rope.unsqueeze(1) + (
            1.0 - p.unsqueeze(-1)
        ) * mu_background.unsqueeze(1)
        per_pixel = ((colors - render) ** 2).sum(-1) - (
            (colors - mu_background.unsqueeze(1)) ** 2
        ).sum(-1)
    return (per_pixel * mask).sum(1)


def _prepare(images, points, options):
    """Checked inputs of a loss evaluation: (options, float images, points, band radius px)."""
    options = options or ImageLossOptions()
    images = _as_float_images(images)
    _check_points(points)
    return options, images, points.to(images.dtype), options.sigma_px * options.radius_sigmas


def _check_points(points: torch.Tensor) -> None:
    if points.dim() != 3 or points.shape[-1] != 2 or points.shape[1] < 2:
        raise ValueError(f"points have shape {tuple(points.shape)}, expected (B, N >= 2, 2)")
    if not bool(torch.isfinite(points).all()):
        raise ValueError("points contain NaN or Inf")


WINDOW_BUDGET = 4_000_000
"""Segment-window pixels evaluated at once (about 100 bytes of temporaries each): ``image_loss``
splits a batch into groups of images below it, so one chain with long segments (a network's
zigzag far off the rope) does not widen every image's windows."""


def image_loss(
    images: torch.Tensor,
    points: torch.Tensor,
    options: ImageLossOptions | None = None,
    models=None,
    window_budget: int = WINDOW_BUDGET,
) -> torch.Tensor:
    """The loss per image (B,), evaluated in a window around each segment. ``models`` holds the
    colour models fixed (as returned by ``last_models()`` after a call), for finite differences.
    Images are evaluated in groups of similar window size of at most ``window_budget`` window
    pixels (a single image may exceed it); the result does not depend on the grouping."""
    options, images, points, radius = _prepare(images, points, options)
    with torch.no_grad():
        half = _window_half(points, radius)
        cost = (points.shape[1] - 1) * (2 * half + 1) ** 2
    groups: list[list[int]] = [[]]
    for i in torch.argsort(half, stable=True).tolist():  # each image costs at most the newest
        if groups[-1] and (len(groups[-1]) + 1) * int(cost[i]) > window_budget:
            groups.append([])
        groups[-1].append(i)
    if len(groups) == 1:
        return _windowed_loss(images, points, options, models, radius)
    losses, fitted = [], []
    for group in groups:
        index = torch.tensor(group)
        chosen = None if models is None else _select_models(models, index)
        losses.append(_windowed_loss(images[index], points[index], options, chosen, radius))
        if models is None:  # given models are not refitted: nothing to collect
            fitted.append(color_responsibility.last_models)
    inverse = torch.argsort(torch.tensor([i for group in groups for i in group]))
    if fitted:
        color_responsibility.last_models = tuple(
            tuple(torch.cat([f[k][j] for f in fitted])[inverse] for j in range(3)) for k in range(2)
        )
    return torch.cat(losses)[inverse]


def _window_half(points: torch.Tensor, radius: float) -> torch.Tensor:
    """Half the side of each image's segment windows (B,): its longest segment and the band."""
    longest = (points[:, 1:] - points[:, :-1]).norm(dim=-1).amax(1)
    return torch.ceil(longest / 2 + radius).to(torch.long) + 1


def _select_models(models, index: torch.Tensor):
    """The colour models (rope, background) of the images ``index``."""
    return tuple(tuple(t[index] for t in model) for model in models)


def _windowed_loss(images, points, options: ImageLossOptions, models, radius: float):
    bsz, height, width, _ = images.shape
    a, b = points[:, :-1], points[:, 1:]  # (B, S, 2)
    segments = a.shape[1]
    with torch.no_grad():
        half = int(_window_half(points, radius).max())
        centre = torch.round((a + b) / 2).to(torch.long)  # (B, S, 2)
        offsets = torch.arange(-half, half + 1, device=images.device)
        grid = torch.stack(torch.meshgrid(offsets, offsets, indexing="xy"), -1).reshape(-1, 2)
        pix = centre.unsqueeze(2) + grid.view(1, 1, -1, 2)  # (B, S, K, 2) integer (u, v)
        inside = (
            (pix[..., 0] >= 0) & (pix[..., 0] < width) & (pix[..., 1] >= 0) & (pix[..., 1] < height)
        )
        flat = pix[..., 1].clamp(0, height - 1) * width + pix[..., 0].clamp(0, width - 1)
        d2 = segment_distance2(pix.to(points.dtype), a.unsqueeze(2), b.unsqueeze(2))  # (B, S, K)
        in_band = inside & (d2 < radius * radius)
        d2_band = torch.where(in_band, d2, torch.full_like(d2, math.inf))
        best = torch.full((bsz, height * width), math.inf, dtype=d2.dtype, device=d2.device)
        best.scatter_reduce_(1, flat.view(bsz, -1), d2_band.view(bsz, -1), reduce="amin")
        # Ties go to the lowest segment index, as in the C++ renderer.
        is_min = in_band & (d2_band == best.gather(1, flat.view(bsz, -1)).view_as(d2))
        seg_index = torch.arange(segments, device=d2.device).view(1, -1, 1).expand_as(d2)
        first = torch.full((bsz, height * width), segments, dtype=torch.long, device=d2.device)
        first.scatter_reduce_(
            1,
            flat.view(bsz, -1),
            torch.where(is_min, seg_index, torch.full_like(seg_index, segments)).reshape(bsz, -1),
            reduce="amin",
        )
        winner = is_min & (seg_index == first.gather(1, flat.view(bsz, -1)).view_as(d2))
        # A pixel seen in several windows of the same segment? Windows of one segment are
        # distinct pixels, so each band pixel has exactly one winner entry.
        # Keep only the winning entries (one per band pixel), padded to the largest band.
        winner = winner.view(bsz, -1)
        count = winner.sum(1)
        keep = int(count.max())
        order = torch.argsort((~winner).to(torch.int8), dim=1, stable=True)[:, :keep]
        mask = (torch.arange(keep, device=d2.device).view(1, -1) < count.view(-1, 1)).to(
            images.dtype
        )
        pixels = flat.view(bsz, -1).gather(1, order)
        colors = images.view(bsz, -1, 3).gather(1, pixels.unsqueeze(-1).expand(-1, -1, 3))
        # The kept entries' pixels and segments: their distances are computed again with
        # gradient, so the autograd graph holds the band, not every window.
        kept_pix = pix.view(bsz, -1, 2).gather(1, order.unsqueeze(-1).expand(-1, -1, 2))
        kept_segment = (order // grid.shape[0]).unsqueeze(-1).expand(-1, -1, 2)
        del pix, inside, flat, d2, in_band, d2_band, best, is_min, first, winner
    d2_kept = segment_distance2(
        kept_pix.to(points.dtype), a.gather(1, kept_segment), b.gather(1, kept_segment)
    )
    p = torch.exp(-d2_kept / options.sigma_px**2)
    return _pixel_loss(p, colors, mask, options, models)


def last_models():
    """The colour models (rope, background) fitted by the latest loss evaluation."""
    return color_responsibility.last_models


def image_loss_dense(
    images: torch.Tensor, points: torch.Tensor, options: ImageLossOptions | None = None
) -> torch.Tensor:
    """The reference form: every pixel against every segment, then the same band and loss."""
    options, images, points, radius = _prepare(images, points, options)
    bsz, height, width, _ = images.shape
    v, u = torch.meshgrid(
        torch.arange(height, dtype=images.dtype),
        torch.arange(width, dtype=images.dtype),
        indexing="ij",
    )
    pix = torch.stack([u, v], -1).view(1, -1, 1, 2)  # (1, HW, 1, 2)
    d2 = segment_distance2(pix, points[:, None, :-1], points[:, None, 1:])  # (B, HW, S)
    dmin, _ = d2.min(dim=-1)  # first index on ties
    mask = (dmin < radius * radius).to(images.dtype)
    p = torch.exp(-dmin / options.sigma_px**2)
    return _pixel_loss(p, images.view(bsz, -1, 3), mask, options)
