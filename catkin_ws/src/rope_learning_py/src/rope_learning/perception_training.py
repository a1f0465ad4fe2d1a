"""Training and evaluation of the perception networks.

Loss: the mean over the network's levels (9, 17, 33 and 65 points for coarse to fine, 65 for the
direct baseline) of the direction-agnostic mean squared point error in normalised image
coordinates, each level against the true chain subsampled to its points. Adam with a cosine decay
of the learning rate, the eight symmetries of the square as augmentation, a validation on held-out
shard files after every epoch, and a checkpoint every epoch that an interrupted run resumes from.

Metrics (paper Table I): ``rms_m``, the root mean square over all points of all images of the
point error in metres under the better ordering per image; ``mean_dev_m`` and ``max_dev_m``, the
mean over images of the average and of the largest point error.
"""

from __future__ import annotations

import dataclasses
import math
import pathlib
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from rope_learning.checkpoints import (
    CheckpointError,
    load_weights,
    read_checkpoint,
    save_checkpoint,
)
from rope_learning.image_loss import segment_distance2
from rope_learning.perception_data import (
    PerceptionData,
    appearance_batch,
    augment_batch,
    dihedral,
    load_perception,
    split_by_file,
    undo_dihedral,
)
from rope_learning.perception_model import (
    POINT_LOSSES,
    PerceptionNet,
    aux_loss,
    interpolate_chain,
    levels_loss,
    load_backbone_weights,
    normalize_images,
    orient_like,
    perception_config,
    perturbed_coarse,
)
from rope_learning.training_run import cosine_learning_rate, options_from_dict, resume_run

CHECKPOINT_KIND = "perception"


@dataclass
class PerceptionTrainOptions:
    epochs: int = 20
    batch_size: int = 32
    learning_rate: float = 1e-3
    final_learning_rate_fraction: float = 0.02
    weight_decay: float = 0.0
    validation_shards: int = 1
    validation_images: int = 1000
    limit: int = 0  # 0: every image of the file; else its first ``limit`` (for tiny runs)
    augment: bool = True
    appearance: bool = False  # appearance_batch on top of the symmetries
    # Its independent rope and table colours and wide arm; False: the augmentation before them
    # (the pretraining of the first two finetuning ablations).
    appearance_scene: bool = True
    grad_clip: float = 5.0
    # Teacher-forced refinement: besides the coarse head's own chain, the refinement steps also
    # start from the true chain moved by up to this error (metres, perturbed_coarse), their loss
    # added with the weight below. 0: off (the shipped models before it).
    refine_teacher_sigma_m: float = 0.0
    refine_teacher_weight: float = 1.0
    # The coarse level's weight in the loss against 1 for each finer level (levels_loss).
    coarse_loss_weight: float = 1.0
    # Per point: "squared" (the squared distance, whose mean is the metric's square) or
    # "distance" (the distance itself, which pulls a hedged point less than a far one).
    point_loss: str = "squared"
    # The weight of the auxiliary head's dense loss (aux_loss; needs the model key aux_head).
    aux_weight: float = 0.0
    seed: int = 0
    threads: int = 0  # 0: torch's default
    # Weights and batches in torch.channels_last: the same results, 1.36 times faster steps on
    # this CPU (oneDNN's convolutions); speed only, so a run may resume with the other setting.
    channels_last: bool = True

    @classmethod
    def from_dict(cls, values: dict[str, Any], source: str = "options") -> PerceptionTrainOptions:
        return options_from_dict(cls, values, source)


def full_config(config: dict[str, Any]) -> dict[str, Any]:
    """A config with the keys it predates at their defaults; unknown keys are refused."""
    rest = {k: v for k, v in config.items() if k not in ("kind", "preset")}
    return perception_config(config["kind"], config["preset"], **rest)


def build_perception_model(config: dict[str, Any]) -> PerceptionNet:
    """The network of a full config (as perception_config makes); unknown keys are refused."""
    return PerceptionNet(full_config(config))


def load_perception_model(path: str | pathlib.Path) -> tuple[PerceptionNet, dict[str, Any]]:
    """The model of a checkpoint in eval mode, and the checkpoint dict."""
    payload = read_checkpoint(path, CHECKPOINT_KIND)
    try:
        model = build_perception_model(payload["config"])
    except (KeyError, ValueError, TypeError) as error:
        raise CheckpointError(
            f"checkpoint {path}: config {payload['config']} is unusable: {error}"
        ) from error
    load_weights(path, model, payload["state_dict"])
    return model.eval(), payload


SYMMETRIES = (1, 8)


@torch.no_grad()
def predict(
    model: PerceptionNet,
    images: torch.Tensor,
    batch_size: int = 64,
    coarse: torch.Tensor | None = None,
    passes: int = 1,
    symmetries: int = 1,
) -> torch.Tensor:
    """65 points (N, 65, 2), normalised, for uint8 images (N, 224, 224, 3); ``passes`` as
    :meth:`PerceptionNet.forward`. ``symmetries`` 8: test-time augmentation, the network run on
    each image under the 8 symmetries of the square (``coarse`` transformed alike), each answer
    mapped back, and their point-wise median taken (``symmetric_median``); 8 times the work."""
    if symmetries not in SYMMETRIES:
        raise ValueError(f"symmetries is {symmetries}, expected one of {list(SYMMETRIES)}")
    if symmetries == 1:
        return _predict_once(model, images, batch_size, coarse, passes)
    chains = []
    points = torch.zeros(len(images), 1, 2) if coarse is None else coarse
    for op in range(8):
        turned, seed = dihedral(images, points, op)
        out = _predict_once(
            model, turned.contiguous(), batch_size, None if coarse is None else seed, passes
        )
        chains.append(undo_dihedral(out, op))
    return symmetric_median(torch.stack(chains))


def symmetric_median(chains: torch.Tensor) -> torch.Tensor:
    """The point-wise median (the mean of the two middle values for an even count) of M chains
    (M, N, 65, 2) of the same images, after turning each to the ordering that fits the median of
    the chains turned like the first (a rope has no preferred end) -> (N, 65, 2), in the first
    chain's ordering."""

    def median(stack: torch.Tensor) -> torch.Tensor:
        ordered = stack.sort(dim=0).values
        m = len(stack)
        return 0.5 * (ordered[(m - 1) // 2] + ordered[m // 2])

    first = median(torch.stack([orient_like(chains[0], c) for c in chains]))
    return median(torch.stack([orient_like(first, c) for c in chains]))


def _predict_once(
    model: PerceptionNet,
    images: torch.Tensor,
    batch_size: int,
    coarse: torch.Tensor | None,
    passes: int,
) -> torch.Tensor:
    was_training = model.training
    model.eval()
    device = next(model.parameters()).device
    out = []
    for first in range(0, len(images), batch_size):
        batch = normalize_images(images[first : first + batch_size].to(device))
        seed = None if coarse is None else coarse[first : first + batch_size].to(device)
        out.append(model(batch, seed, passes).cpu())
    model.train(was_training)
    return torch.cat(out) if out else torch.empty(0, 65, 2)


@torch.no_grad()
def recalibrate_batch_norm(
    model: PerceptionNet, images: torch.Tensor, batch_size: int = 32, batches: int = 50
) -> None:
    """Sets every batch norm's running mean and variance to their averages over ``batches``
    batches of ``images`` under the current weights ("precise BN"). The running averages kept
    during training trail weights that move quickly and made eval-mode errors several times the
    training ones here (epoch 7: 151 mm eval mode against 63 mm with batch statistics or after
    this recalibration)."""
    frozen = set(model.backbone.modules()) if model.config.get("freeze_backbone") else set()
    norms = [
        m
        for m in model.modules()
        if isinstance(m, torch.nn.modules.batchnorm._BatchNorm) and m not in frozen
    ]
    if not norms:
        return
    was_training = model.training
    device = next(model.parameters()).device
    momenta = [m.momentum for m in norms]
    for m in norms:
        m.reset_running_stats()
        m.momentum = None  # a cumulative average over the batches below
    model.train()
    count = min(len(images), batch_size * batches)
    for first in range(0, count, batch_size):
        model(normalize_images(images[first : first + batch_size].to(device)))
    for m, momentum in zip(norms, momenta, strict=False):
        m.momentum = momentum
    model.train(was_training)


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


def plot_history(history: list[dict[str, float]], path: pathlib.Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    epochs = [h["epoch"] for h in history]
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    ax[0].plot(epochs, [h["train_loss"] for h in history], "o-")
    ax[0].set_yscale("log")
    ax[0].set_xlabel("epoch")
    ax[0].set_ylabel("training loss (normalised units^2)")
    ax[1].plot(epochs, [1000 * h["val_rms_m"] for h in history], "o-", label="validation RMS")
    ax[1].plot(
        epochs, [1000 * h["train_rms_m"] for h in history], "s--", label="training RMS (subset)"
    )
    ax[1].set_xlabel("epoch")
    ax[1].set_ylabel("point error RMS (mm)")
    ax[1].set_yscale("log")
    ax[1].legend()
    for a in ax:
        a.grid(alpha=0.3, which="both")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def training_step(
    model: PerceptionNet,
    optimizer: torch.optim.Optimizer,
    parameters: list[torch.nn.Parameter],
    images: torch.Tensor,
    points: torch.Tensor,
    options: PerceptionTrainOptions,
    generator: torch.Generator,
    workspace_m: float,
) -> float:
    """One optimizer step on a batch (uint8 images (B, H, W, 3), points (B, 65, 2)) with the
    options' augmentations and losses; returns the loss (not finite: no step taken)."""
    dev = next(model.parameters()).device
    if options.augment:
        images, points = augment_batch(images, points, generator)
    if options.appearance:
        images = appearance_batch(images, generator, options.appearance_scene)
    batch = normalize_images(images.to(dev))
    if options.channels_last:
        batch = batch.contiguous(memory_format=torch.channels_last)
    features, pooled = model.backbone(batch)
    points = points.to(dev)
    loss = levels_loss(
        model.levels_from_features(features, pooled),
        points,
        options.coarse_loss_weight,
        options.point_loss,
    )
    if options.refine_teacher_sigma_m > 0 and model.kind == "coarse_to_fine":
        sigma = options.refine_teacher_sigma_m * 2.0 / workspace_m  # normalised units
        start = perturbed_coarse(points.cpu(), sigma, generator).to(dev)
        taught = model.levels_from_features(features, pooled, start)[1:]
        loss = loss + options.refine_teacher_weight * levels_loss(
            taught, points, point_loss=options.point_loss
        )
    if options.aux_weight > 0:
        loss = loss + options.aux_weight * aux_loss(model.aux_head(features[2]), points)
    if not torch.isfinite(loss):
        return float(loss.item())
    optimizer.zero_grad(set_to_none=True)
    loss.backward()
    if options.grad_clip > 0:
        torch.nn.utils.clip_grad_norm_(parameters, options.grad_clip)
    optimizer.step()
    return float(loss.item())


def train_perception(
    model_config: dict[str, Any],
    options: PerceptionTrainOptions,
    data_path: str | pathlib.Path,
    out_path: str | pathlib.Path,
    device: str = "cpu",
    resume: bool = True,
    progress: bool = True,
    log: Callable[[str], None] = print,
    backbone_weights: str | None = None,
    init_checkpoint: str | None = None,
) -> dict[str, Any]:
    """Trains a model, writing ``out_path`` (rewritten every epoch) and its curves (.png).

    A checkpoint at ``out_path`` of the same config and options is resumed after its last epoch;
    one of another config or options is an error."""
    out_path = pathlib.Path(out_path)
    if options.point_loss not in POINT_LOSSES:
        raise ValueError(
            f"training option point_loss is {options.point_loss!r}, expected one of "
            f"{sorted(POINT_LOSSES)}"
        )
    if options.aux_weight > 0 and not model_config.get("aux_head"):
        raise ValueError(
            f"training option aux_weight is {options.aux_weight}, but the model has no aux_head"
        )
    if options.threads > 0:
        torch.set_num_threads(options.threads)
    torch.manual_seed(options.seed)
    dev = torch.device(device)
    data = load_perception(data_path, options.limit or None)
    train_index, val_index = split_by_file(len(data), data.shard_size, options.validation_shards)
    train, val = data.subset(train_index), data.subset(val_index[: options.validation_images])
    if len(val) == 0:
        val = train.subset(np.arange(min(len(train), options.validation_images)))
    probe = train.subset(np.arange(0, len(train), max(1, len(train) // 500)))
    workspace = data.camera.workspace_m
    model = build_perception_model(model_config)
    if backbone_weights:
        loaded = load_backbone_weights(model, backbone_weights)
        log(f"backbone weights from {backbone_weights}: {len(loaded)} tensors")
    if init_checkpoint:
        source = read_checkpoint(init_checkpoint, CHECKPOINT_KIND)
        if full_config(source["config"]) != full_config(model_config):
            raise CheckpointError(
                f"checkpoint {init_checkpoint} has config {source['config']}, this run "
                f"{model_config}: --init-checkpoint needs the same network"
            )
        load_weights(init_checkpoint, model, source["state_dict"])
        log(f"weights from {init_checkpoint}")
    model = model.to(dev)
    if options.channels_last:
        model = model.to(memory_format=torch.channels_last)
    parameters = [p for p in model.parameters() if p.requires_grad]
    optimizer = torch.optim.Adam(
        parameters, lr=options.learning_rate, weight_decay=options.weight_decay
    )
    options_dict = dataclasses.asdict(options)
    history, start_epoch = resume_run(
        out_path,
        CHECKPOINT_KIND,
        model_config,
        options,
        model,
        optimizer,
        options.epochs,
        log,
        resume=resume,
        ignore=frozenset({"channels_last"}),
    )
    steps_per_epoch = math.ceil(len(train) / options.batch_size)
    total_steps = steps_per_epoch * options.epochs
    log(
        f"training {model_config['kind']} ({model_config['preset']}) on {len(train)} images, "
        f"validating on {len(val)}; {options.epochs} epochs of {steps_per_epoch} steps, "
        f"{sum(p.numel() for p in parameters)} trainable parameters, device {dev}, "
        f"{torch.get_num_threads()} threads"
    )
    model.train()
    for epoch in range(start_epoch, options.epochs):
        generator = torch.Generator().manual_seed(options.seed * 1000 + epoch)
        order = torch.randperm(len(train), generator=generator)
        losses, began = [], time.monotonic()
        bar = tqdm(
            range(steps_per_epoch),
            desc=f"epoch {epoch + 1}/{options.epochs}",
            disable=not progress,
            leave=False,
            mininterval=5.0,
        )
        for step in bar:
            for group in optimizer.param_groups:
                group["lr"] = cosine_learning_rate(
                    options.learning_rate,
                    options.final_learning_rate_fraction,
                    (epoch * steps_per_epoch + step) / total_steps,
                )
            chosen = order[step * options.batch_size : (step + 1) * options.batch_size]
            loss = training_step(
                model,
                optimizer,
                parameters,
                train.images[chosen],
                train.points[chosen],
                options,
                generator,
                workspace,
            )
            if not math.isfinite(loss):
                raise FloatingPointError(f"training loss is {loss} at epoch {epoch + 1}")
            losses.append(loss)
            if step % 20 == 0:
                bar.set_postfix(loss=f"{np.mean(losses[-20:]):.5f}")
        calibration = train.images[order[: 50 * options.batch_size]]
        if options.appearance:
            # The statistics of what the network is trained to see, not of the plain renders
            # alone: with plain-render statistics, eval-mode predictions on other scenes broke
            # (0.29 m RMS on real-domain frames, 0.16 m with their own statistics).
            calibration = appearance_batch(calibration, generator, options.appearance_scene)
        recalibrate_batch_norm(model, calibration)
        val_metrics = perception_metrics(predict(model, val.images), val.points, workspace)
        train_metrics = perception_metrics(predict(model, probe.images), probe.points, workspace)
        metrics = {
            "epoch": epoch + 1,
            "train_loss": float(np.mean(losses)),
            "epoch_s": time.monotonic() - began,
            "val_rms_m": val_metrics["rms_m"],
            "val_mean_dev_m": val_metrics["mean_dev_m"],
            "val_max_dev_m": val_metrics["max_dev_m"],
            "train_rms_m": train_metrics["rms_m"],
        }
        history.append(metrics)
        log(
            f"epoch {epoch + 1}/{options.epochs}: loss {metrics['train_loss']:.5f}, RMS "
            f"training {1000 * metrics['train_rms_m']:.1f} mm, validation "
            f"{1000 * metrics['val_rms_m']:.1f} mm ({metrics['epoch_s']:.0f} s)"
        )
        save_checkpoint(
            out_path,
            CHECKPOINT_KIND,
            model_config,
            model,
            metrics,
            extra={
                "options": options_dict,
                "optimizer": optimizer.state_dict(),
                "history": history,
                "epoch": epoch + 1,
                "data": {
                    "path": str(data_path),
                    "train_images": len(train),
                    "validation_images": len(val),
                    "workspace_m": workspace,
                    "backbone_weights": backbone_weights,
                    "init_checkpoint": init_checkpoint,
                },
            },
        )
        plot_history(
            history, out_path.with_suffix(".png"), f"{model_config['kind']}: {out_path.name}"
        )
    return history[-1] if history else {}


__all__ = [
    "CHECKPOINT_KIND",
    "PerceptionData",
    "PerceptionTrainOptions",
    "build_perception_model",
    "curve_errors_m",
    "curve_metrics",
    "error_metrics",
    "load_perception_model",
    "perception_metrics",
    "point_errors_m",
    "predict",
    "recalibrate_batch_norm",
    "train_perception",
    "training_step",
]
