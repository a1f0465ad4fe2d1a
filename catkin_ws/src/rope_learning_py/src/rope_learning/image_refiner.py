"""Rope state refinement in torch: the twin of rope_estimator_cpp's RopeRefiner (same loss, same
chain regulariser, same Adam with the step halved whenever the loss rises), used to measure the
C++ refiner against (bench_refine) and by tools that stay in Python."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import torch

from rope_learning.image_loss import ImageLossOptions, image_loss


@dataclass(frozen=True)
class RefinerOptions:
    loss: ImageLossOptions = field(default_factory=ImageLossOptions)
    length_weight: float = 200.0
    bending_weight: float = 200.0
    max_bend_rad: float = 1.0
    max_iterations: int = 40
    step_px: float = 0.5
    step_decay: float = 0.5
    min_step_px: float = 0.02
    min_iterations: int = 5
    tolerance: float = 1e-4
    patience: int = 5
    fixed_iterations: bool = False  # run exactly max_iterations (for timing)


def chain_regularizer(points: torch.Tensor, options: RefinerOptions) -> torch.Tensor:
    """Equal segment lengths and bounded bending, per rope (B,); points (B, N, 2) in pixels."""
    e = points[:, 1:] - points[:, :-1]
    lengths = e.norm(dim=-1)
    rel = lengths / lengths.mean(dim=1, keepdim=True) - 1.0
    r = options.length_weight * (rel**2).sum(1)
    e1, e2 = e[:, :-1], e[:, 1:]
    cos = (e1 * e2).sum(-1) / (e1.norm(dim=-1) * e2.norm(dim=-1)).clamp(min=1e-12)
    excess = (math.cos(options.max_bend_rad) - cos).clamp(min=0.0)
    return r + options.bending_weight * (excess**2).sum(1)


def refine(image: torch.Tensor, initial: torch.Tensor, options: RefinerOptions | None = None):
    """Refines one rope: image (H, W, 3), initial (N, 2) pixels. Returns (points, losses)."""
    options = options or RefinerOptions()
    x = initial.detach().to(torch.float64).clone()
    m = torch.zeros_like(x)
    v = torch.zeros_like(x)
    beta1, beta2, eps = 0.9, 0.999, 1e-8
    step = options.step_px
    best, best_loss, losses = x.clone(), math.inf, []
    images = image[None]
    for it in range(options.max_iterations):
        p = x.clone().requires_grad_(True)
        total = image_loss(images, p[None], options.loss) + chain_regularizer(p[None], options)
        total.sum().backward()
        loss = total.item()
        losses.append(loss)
        if loss < best_loss:
            best_loss, best = loss, x.clone()
        elif not options.fixed_iterations:
            step *= options.step_decay
        if not options.fixed_iterations:
            if step < options.min_step_px:
                break
            n = len(losses)
            if n > max(options.min_iterations, options.patience):
                before = losses[n - 1 - options.patience]
                if before - best_loss < options.tolerance * max(1.0, abs(before)):
                    break
        g = p.grad
        m = beta1 * m + (1 - beta1) * g
        v = beta2 * v + (1 - beta2) * g * g
        c1, c2 = 1 - beta1 ** (it + 1), 1 - beta2 ** (it + 1)
        x = x - step * (m / c1) / ((v / c2).sqrt() + eps)
    return best, losses
