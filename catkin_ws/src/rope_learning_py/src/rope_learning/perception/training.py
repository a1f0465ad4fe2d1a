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

import math
import pathlib
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from queue import Queue
from typing import Any

import numpy as np
import torch

from rope_learning.perception.data import (
    appearance_batch,
    augment_batch,
    concatenate,
    load_perception,
    split_by_file,
)
from rope_learning.perception.dense import BatchSum, DenseNet, dense_loss
from rope_learning.perception.inference import (
    CHECKPOINT_KIND,
    build_perception_model,
    full_config,
    predict,
)
from rope_learning.perception.losses import POINT_LOSSES, aux_loss, levels_loss, perturbed_coarse
from rope_learning.perception.metrics import perception_metrics
from rope_learning.perception.model import (
    PerceptionNet,
    load_backbone_weights,
    normalize_images,
)
from rope_learning.training import distributed
from rope_learning.training.checkpoints import load_init_weights
from rope_learning.training.curves import curve_figure, epochs_of, plot_training_loss, save_curves
from rope_learning.training.devices import autocast, check_amp, to_device
from rope_learning.training.fit import FitRun, progress_bar, set_learning_rate
from rope_learning.training.run import options_from_dict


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
    # Mixed precision of the forward passes: "none" or "bf16" (torch.autocast; the losses and
    # the optimizer stay in float32).
    amp: str = "none"
    # Batches prepared (indexed, augmented, pinned for a GPU) by a background thread this many
    # steps ahead: the same batches, in the same order; speed only, so a run may resume with
    # another value. 0: in the training loop itself.
    prefetch: int = 0

    @classmethod
    def from_dict(cls, values: dict[str, Any], source: str = "options") -> PerceptionTrainOptions:
        return options_from_dict(cls, values, source)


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
    forward = model.maps if isinstance(model, DenseNet) else model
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
    with distributed.local_statistics():  # every data-parallel process sees these same images
        for first in range(0, count, batch_size):
            forward(normalize_images(images[first : first + batch_size].to(device)))
    for m, momentum in zip(norms, momenta, strict=False):
        m.momentum = momentum
    model.train(was_training)


def plot_history(history: list[dict[str, float]], path: pathlib.Path, title: str) -> None:
    fig, ax = curve_figure(2)
    plot_training_loss(ax[0], history, "training loss (normalised units^2)")
    epochs = epochs_of(history)
    ax[1].plot(epochs, [1000 * h["val_rms_m"] for h in history], "o-", label="validation RMS")
    ax[1].plot(
        epochs, [1000 * h["train_rms_m"] for h in history], "s--", label="training RMS (subset)"
    )
    ax[1].set_xlabel("epoch")
    ax[1].set_ylabel("point error RMS (mm)")
    ax[1].set_yscale("log")
    ax[1].legend()
    save_curves(fig, ax, path, title, grid="both")


def perception_loss(
    model: PerceptionNet,
    batch: torch.Tensor,
    points: torch.Tensor,
    start: torch.Tensor | None,
    options: PerceptionTrainOptions,
    batch_sum: BatchSum | None = None,
) -> torch.Tensor:
    """The training loss of normalised images ``batch`` against ``points`` (B, 65, 2): the dense
    kind's own loss, or the levels' loss, with the refinement also taught from ``start`` (the
    perturbed true chains; None: not) and the auxiliary head's loss where the options ask.
    ``batch_sum``: for a data-parallel process's rows, as in dense.trace_loss."""
    with autocast(batch.device, options.amp):
        if model.kind == "dense":
            maps = model.maps(batch)
            maps = tuple(m.float() for m in maps) if isinstance(maps, tuple) else maps.float()
            return dense_loss(model, maps, points, batch_sum)
        features, pooled = model.backbone(batch)
        loss = levels_loss(
            [level.float() for level in model.levels_from_features(features, pooled)],
            points,
            options.coarse_loss_weight,
            options.point_loss,
        )
        if start is not None:
            taught = model.levels_from_features(features, pooled, start)[1:]
            loss = loss + options.refine_teacher_weight * levels_loss(
                [level.float() for level in taught], points, point_loss=options.point_loss
            )
        if options.aux_weight > 0:
            loss = loss + options.aux_weight * aux_loss(
                model.aux_head(features[2]).float(), points, batch_sum
            )
    return loss


@dataclass
class PreparedBatch:
    """A batch ready for the device: this process's rows of the augmented global batch."""

    images: torch.Tensor  # uint8 (b, H, W, 3)
    points: torch.Tensor  # (b, 65, 2)
    start: torch.Tensor | None  # the teacher's perturbed coarse chains, or None
    count: int  # rows of the global batch


def prepare_batch(
    images: torch.Tensor,
    points: torch.Tensor,
    options: PerceptionTrainOptions,
    generator: torch.Generator,
    workspace_m: float,
    kind: str,
    world: distributed.World,
    pin: bool = False,
) -> PreparedBatch:
    """The CPU half of a training step, every draw of ``generator`` in it: the augmentations and
    the teacher's chains drawn for the whole global batch, then this process's rows (in pinned
    memory with ``pin``, for a copy to the GPU that overlaps the step before it)."""
    if options.augment:
        images, points = augment_batch(images, points, generator)
    if options.appearance:
        images = appearance_batch(images, generator, options.appearance_scene)
    start = None
    if options.refine_teacher_sigma_m > 0 and kind == "coarse_to_fine":
        sigma = options.refine_teacher_sigma_m * 2.0 / workspace_m  # normalised units
        start = perturbed_coarse(points, sigma, generator)
    count = len(images)
    if world.active:
        rows = world.rows(count)
        images, points = images[rows], points[rows]
        start = start[rows] if start is not None else None
    if pin:
        images, points = images.pin_memory(), points.pin_memory()
        start = start.pin_memory() if start is not None else None
    return PreparedBatch(images, points, start, count)


def prefetched(batches: Iterator[Any], depth: int) -> Iterator[Any]:
    """``batches`` made by a background thread up to ``depth`` ahead of the one in use (torch's
    operations release the GIL, so the augmentation overlaps the step); in the same order, so the
    one generator they draw from gives the same batches; an error in the thread is raised here."""
    if depth <= 0:
        yield from batches
        return
    queue: Queue = Queue(maxsize=depth)
    done = object()

    def fill() -> None:
        try:
            for batch in batches:
                queue.put(batch)
            queue.put(done)
        except BaseException as error:  # handed to the consumer
            queue.put(error)

    worker = threading.Thread(target=fill, name="prefetch", daemon=True)
    worker.start()
    while True:
        item = queue.get()
        if item is done:
            break
        if isinstance(item, BaseException):
            raise item
        yield item
    worker.join()


def run_step(
    model: PerceptionNet,
    optimizer: torch.optim.Optimizer,
    parameters: list[torch.nn.Parameter],
    batch: PreparedBatch,
    options: PerceptionTrainOptions,
    step_module: torch.nn.Module | None = None,
    world: distributed.World | None = None,
) -> float:
    """The device half of a training step: the loss of a prepared batch and the optimizer step;
    returns the loss of this process's rows (not finite: no step taken)."""
    world = world or distributed.World()
    dev = next(model.parameters()).device
    if batch.start is not None:
        images, points, start = to_device(dev, batch.images, batch.points, batch.start)
    else:
        (images, points), start = to_device(dev, batch.images, batch.points), None
    normalised = normalize_images(images)
    if options.channels_last:
        normalised = normalised.contiguous(memory_format=torch.channels_last)
    if step_module is None:
        loss = perception_loss(model, normalised, points, start, options)
    else:
        loss = step_module(
            normalised, points, start, options, world.tensor_sum if world.active else None
        )
    weight = world.share(len(images), batch.count) if world.active else None
    return _optimizer_step(loss, optimizer, parameters, options, weight)


def training_step(
    model: PerceptionNet,
    optimizer: torch.optim.Optimizer,
    parameters: list[torch.nn.Parameter],
    images: torch.Tensor,
    points: torch.Tensor,
    options: PerceptionTrainOptions,
    generator: torch.Generator,
    workspace_m: float,
    step_module: torch.nn.Module | None = None,
    world: distributed.World | None = None,
) -> float:
    """One optimizer step on a batch (uint8 images (B, H, W, 3), points (B, 65, 2)) with the
    options' augmentations and losses; returns the loss (not finite: no step taken).

    Under several processes (``world``) the batch is the global one: the augmentations are drawn
    for all of it, this process trains on its rows through ``step_module`` (the model's
    ``perception_loss`` in DistributedDataParallel), and the returned loss is its rows' mean."""
    world = world or distributed.World()
    batch = prepare_batch(images, points, options, generator, workspace_m, model.kind, world)
    return run_step(model, optimizer, parameters, batch, options, step_module, world)


def _optimizer_step(
    loss: torch.Tensor,
    optimizer: torch.optim.Optimizer,
    parameters: list[torch.nn.Parameter],
    options: PerceptionTrainOptions,
    weight: float | None = None,
) -> float:
    if not torch.isfinite(loss):
        return float(loss.item())
    optimizer.zero_grad(set_to_none=True)
    (loss if weight is None else loss * weight).backward()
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
    extra_data: list[str] | None = None,
    world: distributed.World | None = None,
) -> dict[str, Any]:
    """Trains a model, writing ``out_path`` (rewritten every epoch) and its curves (.png).
    ``extra_data``: more perception files whose images all train (validation stays on
    ``data_path``'s last shards), for example real-domain renders beside the plain ones.

    A checkpoint at ``out_path`` of the same config and options is resumed after its last epoch;
    one of another config or options is an error.

    Under torchrun (``world``, by default the one ``distributed.setup`` joined) each process
    trains on its rows of every global batch, the batch norms normalise over the whole batch, and
    rank 0 validates and writes; see ``rope_learning.training.distributed``."""
    out_path = pathlib.Path(out_path)
    world = world or distributed.current()
    log, progress = world.log(log), progress and world.main
    check_amp(options.amp, device)
    if options.point_loss not in POINT_LOSSES:
        raise ValueError(
            f"training option point_loss is {options.point_loss!r}, expected one of "
            f"{sorted(POINT_LOSSES)}"
        )
    if model_config["kind"] == "dense" and (
        options.aux_weight > 0 or options.refine_teacher_sigma_m > 0
    ):
        raise ValueError(
            "training options aux_weight and refine_teacher_sigma_m are for the coarse_to_fine "
            "and direct kinds; the dense kind has its own loss (dense.dense_loss)"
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
    extra = [load_perception(path, options.limit or None) for path in (extra_data or [])]
    if extra:
        train = concatenate([train, *extra])
    if len(val) == 0:
        val = train.subset(np.arange(min(len(train), options.validation_images)))
    probe = train.subset(np.arange(0, len(train), max(1, len(train) // 500)))
    workspace = data.camera.workspace_m
    model = build_perception_model(model_config)
    if backbone_weights:
        loaded = load_backbone_weights(model, backbone_weights)
        log(f"backbone weights from {backbone_weights}: {len(loaded)} tensors")
    if init_checkpoint:
        load_init_weights(init_checkpoint, CHECKPOINT_KIND, model, model_config, full_config)
        log(f"weights from {init_checkpoint}")
    model = model.to(dev)
    if options.channels_last:
        model = model.to(memory_format=torch.channels_last)
    parameters = [p for p in model.parameters() if p.requires_grad]
    optimizer = torch.optim.Adam(
        parameters, lr=options.learning_rate, weight_decay=options.weight_decay
    )
    run = FitRun(
        out_path,
        CHECKPOINT_KIND,
        model_config,
        options,
        model,
        optimizer,
        log,
        resume=resume,
        ignore=frozenset({"channels_last", "prefetch"}),
    )
    step_module = world.wrap(
        distributed.LossModule(model, perception_loss),
        unused_parameters=bool(model_config.get("aux_head")) and options.aux_weight == 0,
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

    def train_epoch(epoch: int, generator: torch.Generator) -> dict[str, Any]:
        order = torch.randperm(len(train), generator=generator)
        losses, sizes, began = [], [], time.monotonic()
        bar = progress_bar(steps_per_epoch, f"epoch {epoch + 1}/{options.epochs}", progress)

        def batches() -> Iterator[PreparedBatch]:
            for step in range(steps_per_epoch):
                chosen = order[step * options.batch_size : (step + 1) * options.batch_size]
                if len(chosen) < world.size:
                    return  # a last batch too small to give every process an image
                yield prepare_batch(
                    train.images[chosen],
                    train.points[chosen],
                    options,
                    generator,
                    workspace,
                    model.kind,
                    world,
                    pin=dev.type == "cuda",
                )

        for step, batch in zip(bar, prefetched(batches(), options.prefetch), strict=False):
            set_learning_rate(optimizer, options, (epoch * steps_per_epoch + step) / total_steps)
            loss = run_step(model, optimizer, parameters, batch, options, step_module, world)
            if not math.isfinite(loss):
                raise FloatingPointError(f"training loss is {loss} at epoch {epoch + 1}")
            losses.append(loss)
            sizes.append(batch.count)
            if step % 20 == 0:
                bar.set_postfix(loss=f"{np.mean(losses[-20:]):.5f}")
        calibration = train.images[order[: 50 * options.batch_size]]
        if options.appearance:
            # The statistics of what the network is trained to see, not of the plain renders
            # alone: with plain-render statistics, eval-mode predictions on other scenes broke
            # (0.29 m RMS on real-domain frames, 0.16 m with their own statistics).
            calibration = appearance_batch(calibration, generator, options.appearance_scene)
        recalibrate_batch_norm(model, calibration)
        if world.active:  # each step's loss over its whole batch, from the processes' parts
            parts = [loss * len(world.rows(size)) for loss, size in zip(losses, sizes, strict=True)]
            losses = [total / size for total, size in zip(world.sum(parts), sizes, strict=True)]
        metrics = {"train_loss": float(np.mean(losses)), "epoch_s": time.monotonic() - began}
        if not world.main:
            return metrics
        val_metrics = perception_metrics(predict(model, val.images), val.points, workspace)
        train_metrics = perception_metrics(predict(model, probe.images), probe.points, workspace)
        return {
            **metrics,
            "val_rms_m": val_metrics["rms_m"],
            "val_mean_dev_m": val_metrics["mean_dev_m"],
            "val_max_dev_m": val_metrics["max_dev_m"],
            "train_rms_m": train_metrics["rms_m"],
        }

    def describe(metrics: dict[str, Any]) -> str:
        return (
            f"epoch {metrics['epoch']}/{options.epochs}: loss {metrics['train_loss']:.5f}, RMS "
            f"training {1000 * metrics['train_rms_m']:.1f} mm, validation "
            f"{1000 * metrics['val_rms_m']:.1f} mm ({metrics['epoch_s']:.0f} s)"
        )

    data_record = {
        "path": str(data_path),
        "train_images": len(train),
        "validation_images": len(val),
        "workspace_m": workspace,
        "backbone_weights": backbone_weights,
        "init_checkpoint": init_checkpoint,
        "extra_data": [str(path) for path in extra_data or []],
    }
    history = run.fit(
        train_epoch,
        describe,
        lambda history, path: plot_history(
            history, path, f"{model_config['kind']}: {out_path.name}"
        ),
        lambda: {"data": data_record},
    )
    return history[-1] if history else {}
