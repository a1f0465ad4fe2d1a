"""Rope state refinement in torch: the twin of rope_estimator_cpp's RopeRefiner (the same two
stages: a rigid pre-alignment of the whole chain along its normalised gradient, then Adam on the
points with the step halved whenever the loss rises; the same loss, band and chain regulariser;
the colour model fitted every ``model_refresh`` evaluations and held in between, the best state
scored again under each new model), used to measure the C++ refiner against (bench_refine) and by
tools that stay in Python."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import torch

from rope_learning.image_loss.loss import ImageLossOptions, image_loss, last_models


def refiner_loss_options(**overrides) -> ImageLossOptions:
    """The image loss as the refiner uses it: summed over a band of 3 sigma (P < 1.3e-4 beyond
    it); its colour model is fitted over RefinerOptions.fit_radius_sigmas."""
    return ImageLossOptions(**{"radius_sigmas": 3.0, **overrides})


@dataclass(frozen=True)
class RefinerOptions:
    loss: ImageLossOptions = field(default_factory=refiner_loss_options)
    model_refresh: int = 8  # evaluations between colour-model fits (1: every evaluation)
    fit_radius_sigmas: float = 4.0  # the band the colour model is fitted over
    rigid_iterations: int = 12
    rigid_step_px: float = 1.0
    rigid_step_growth: float = 1.5
    rigid_sigma_scale: float = 1.5
    length_weight: float = 200.0
    bending_weight: float = 200.0
    max_bend_rad: float = 1.0
    rope_length_px: float = 0.0  # the rope's known length (0: unknown, the image decides)
    rope_length_weight: float = 2.0e4
    max_iterations: int = 40
    step_px: float = 0.5
    step_decay: float = 0.5
    min_step_px: float = 0.02
    min_iterations: int = 5
    tolerance: float = 1e-4
    patience: int = 5
    fixed_iterations: bool = False  # run exactly max_iterations (for timing)


def chain_regularizer(points: torch.Tensor, options: RefinerOptions) -> torch.Tensor:
    """Equal segment lengths and bounded bending, per rope (B,); points (B, N, 2) in pixels; with
    ``rope_length_px`` > 0 also the chain's length held to it (as the C++ ChainRegularizer)."""
    e = points[:, 1:] - points[:, :-1]
    lengths = e.norm(dim=-1)
    rel = lengths / lengths.mean(dim=1, keepdim=True) - 1.0
    r = options.length_weight * (rel**2).sum(1)
    e1, e2 = e[:, :-1], e[:, 1:]
    cos = (e1 * e2).sum(-1) / (e1.norm(dim=-1) * e2.norm(dim=-1)).clamp(min=1e-12)
    excess = (math.cos(options.max_bend_rad) - cos).clamp(min=0.0)
    r = r + options.bending_weight * (excess**2).sum(1)
    if options.rope_length_px > 0:
        relative = lengths.sum(1) / options.rope_length_px - 1.0
        r = r + options.rope_length_weight * relative**2
    return r


class _HeldModel:
    """A stage's colour model: fitted to a state every ``refresh`` evaluations, held between."""

    def __init__(self, loss_options: ImageLossOptions, options: RefinerOptions):
        self.loss_options = loss_options
        self.fit_options = dataclasses.replace(
            loss_options, radius_sigmas=options.fit_radius_sigmas
        )
        self.refresh = options.model_refresh
        self.models = None
        self.age = -1

    def due(self) -> bool:
        return self.age < 0 or self.age >= self.refresh

    def fit(self, images, x) -> None:
        with torch.no_grad():
            image_loss(images, x[None], self.fit_options)
        self.models = last_models()
        self.age = 0

    def loss_and_gradient(self, images, x, options):
        self.age += 1
        p = x.clone().requires_grad_(True)
        image = image_loss(images, p[None], self.loss_options, models=self.models)
        total = image + chain_regularizer(p[None], options)
        total.sum().backward()
        return total.item(), p.grad


def rigid_align(images, initial, options, losses):
    """Stage 1: the chain moved and turned about its centroid, q = (t_x, t_y, theta r_g) in
    pixels, stepped along the best point's normalised gradient (grown by rigid_step_growth after
    an improvement, cut by step_decay after a rise), rendered rigid_sigma_scale times wider;
    appends every total loss to ``losses``."""
    wide = dataclasses.replace(
        options.loss, sigma_px=options.loss.sigma_px * options.rigid_sigma_scale
    )
    held = _HeldModel(wide, options)
    c = initial.mean(0)
    centred = initial - c
    r_g = max(1.0, centred.pow(2).sum(1).mean().sqrt().item())

    def place(q):
        theta = q[2] / r_g
        rot = torch.tensor(
            [[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]],
            dtype=initial.dtype,
        )
        turned = centred @ rot.T
        return turned + c + q[:2], turned

    # Fixed iterations (timing): no cut and no early stop, as refine_image --fixed-iterations.
    decay = 1.0 if options.fixed_iterations else options.step_decay
    min_step = 0.0 if options.fixed_iterations else options.min_step_px
    q = torch.zeros(3, dtype=initial.dtype)
    best_q, best_grad = q.clone(), torch.zeros(3, dtype=initial.dtype)
    step, best_loss = options.rigid_step_px, math.inf

    def gradient(g, turned):
        torque = (turned[:, 0] * g[:, 1] - turned[:, 1] * g[:, 0]).sum() / r_g
        return torch.stack([g[:, 0].sum(), g[:, 1].sum(), torque])

    for it in range(options.rigid_iterations):
        if held.due():
            best_x, best_turned = place(best_q)
            held.fit(images, best_x)
            if it > 0:  # the best so far scored again under the new model
                best_loss, g = held.loss_and_gradient(images, best_x, options)
                best_grad = gradient(g, best_turned)
        x, turned = place(q)
        loss, g = held.loss_and_gradient(images, x, options)
        losses.append(loss)
        if loss < best_loss:
            best_grad = gradient(g, turned)
            best_loss, best_q = loss, q.clone()
            if it > 0:
                step *= options.rigid_step_growth
        else:
            step *= decay
        norm = best_grad.norm().item()
        if not norm > 0.0 or step < min_step:
            break
        q = best_q - step * best_grad / norm
    return place(best_q)[0]


def refine(image: torch.Tensor, initial: torch.Tensor, options: RefinerOptions | None = None):
    """Refines one rope: image (H, W, 3), initial (N, 2) pixels. Returns (points, losses), the
    losses of both stages in order."""
    options = options or RefinerOptions()
    x = initial.detach().to(torch.float64).clone()
    images = image[None]
    losses: list[float] = []
    if options.rigid_iterations > 0:
        x = rigid_align(images, x, options, losses)
    offset = len(losses)
    m = torch.zeros_like(x)
    v = torch.zeros_like(x)
    beta1, beta2, eps = 0.9, 0.999, 1e-8
    step = options.step_px
    best, best_loss = x.clone(), math.inf
    held = _HeldModel(options.loss, options)
    for it in range(options.max_iterations):
        if held.due():
            held.fit(images, best if best_loss < math.inf else x)
            if best_loss < math.inf:  # the best so far scored again under the new model
                best_loss, _ = held.loss_and_gradient(images, best, options)
        loss, g = held.loss_and_gradient(images, x, options)
        losses.append(loss)
        if loss < best_loss:
            best_loss, best = loss, x.clone()
        elif not options.fixed_iterations:
            step *= options.step_decay
        if not options.fixed_iterations:
            if step < options.min_step_px:
                break
            n = len(losses) - offset
            if n > max(options.min_iterations, options.patience):
                before = losses[offset + n - 1 - options.patience]
                if before - best_loss < options.tolerance * max(1.0, abs(before)):
                    break
        m = beta1 * m + (1 - beta1) * g
        v = beta2 * v + (1 - beta2) * g * g
        c1, c2 = 1 - beta1 ** (it + 1), 1 - beta2 ** (it + 1)
        x = x - step * (m / c1) / ((v / c2).sqrt() + eps)
    return best, losses
