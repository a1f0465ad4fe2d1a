"""Self-supervised finetuning of the perception network on unlabelled images (paper Sec. III-B
"Network finetuning", Algorithm 1): an automatic curriculum on the image loss and, between
neighbouring frames, temporal consistency.

Per-image loss. L_i = (ImageLoss(S_i, I_i) + R(S_i)) / (sigma sqrt(pi) len_i): the GMM image loss
of the torch twin (``rope_learning.image_loss``, relative to an empty render, so a good fit is
negative) plus the chain regulariser of the refiner (equal segments, bounded bending), divided by
the rendered rope's mass (a rope of length len_i pixels rendered with width sigma covers
sigma sqrt(pi) len_i pixels; len_i is taken without gradient). The image loss is a sum over the
rope's pixels, so without the division a long rope on a clean image and a short one on a busy image
could not share a threshold; with it, L_i is the loss per pixel of rendered rope: about
log(1e-6) = -13.8 where every rendered pixel is certain rope, 0 for a rope on nothing, and one
threshold means the same on every image.

Algorithm 1, per batch of ``pairs_per_batch`` units (a unit is a pair of neighbouring frames of a
sequence, or one photo): S = Net(I), L_i as above.

- ``batch_norm`` mode: no gradient step at all; only the batch-norm recalibration on the training
  images that ends every epoch of every mode (the label-free adaptation the other modes also get,
  as a baseline of its own).
- ``image_loss`` mode: every sample contributes L_i (no curriculum).
- ``curriculum``: samples with L_i below the threshold contribute L_i; the rest are skipped.
- ``curriculum_temporal``: as ``curriculum``, and in a pair with one frame below and one above
  the threshold, the worse frame is also trained toward the better one's prediction:
  ``temporal_weight`` * mean over points of |StopGradient(S_better) - S_worse|^2 (pixels^2,
  the better ordering of the two chains). Pairs with both frames above are skipped.

The batch's loss is the mean of its contributions. The threshold starts at the ``quantile`` (10 %
by default) of the training samples' L_i under the pretrained network (eval mode); when the number
of effective samples of an epoch (those that contributed anything) has not exceeded the best so far
for ``relax_patience`` (2) epochs, the threshold is relaxed by ``relax_factor`` (0.98): a negative
threshold is multiplied by it (towards 0, admitting more), a positive one divided. Adam. Batch
norm is recalibrated on the training images after every epoch (as in pretraining), unless
``freeze_batch_norm`` keeps the pretrained statistics throughout. The true states
of simulated sequences are used for the validation curve only, never in training.
"""

from __future__ import annotations

import dataclasses
import math
import pathlib
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import cv2
import h5py
import numpy as np
import torch
from tqdm import tqdm

from rope_common.topdown_camera import TopDownCamera
from rope_learning.checkpoints import save_checkpoint
from rope_learning.image_loss import ImageLossOptions, image_loss
from rope_learning.image_refiner import RefinerOptions, chain_regularizer
from rope_learning.perception_data import IMAGE_SIZE, dihedral
from rope_learning.perception_inference import fit_image
from rope_learning.perception_model import PerceptionNet, normalize_images, orient_like
from rope_learning.perception_training import (
    CHECKPOINT_KIND,
    perception_metrics,
    predict,
    recalibrate_batch_norm,
)
from rope_learning.training_run import options_from_dict, resume_run

MODES = ("batch_norm", "image_loss", "curriculum", "curriculum_temporal")


@dataclass
class FinetuneOptions:
    epochs: int = 8
    pairs_per_batch: int = 24  # units per batch: 24 pairs are the paper's 48 images
    learning_rate: float = 1e-4
    mode: str = "curriculum_temporal"
    quantile: float = 0.10
    relax_factor: float = 0.98
    relax_patience: int = 2
    temporal_weight: float = 0.01  # per pixel^2 of mean squared point distance
    sigma_px: float = 2.0
    loss: str = "gmm"
    # The refiner clips dL/dP so that covered background-coloured pixels exert no force (an
    # occluder is not pushed away). Over thousands of network updates that lets chains grow over
    # the background for free: with clipping, chains came out 1.6-3 times the rope's length in
    # zigzags. Finetuning uses the unclipped gradient; the curriculum keeps the occluded frames out.
    clip_occlusion: bool = False
    augment: bool = True  # the same symmetry of the square for both frames of a pair
    # The batch norms keep the pretrained network's statistics: eval mode through the forward
    # passes of training, and no recalibration after an epoch (the batch_norm mode then changes
    # nothing). Tried because recalibrating on the 630 training frames cost the recoloured
    # pretraining 28 % of its test RMS; frozen, the weights drift from the statistics and it was
    # worse still (README, the ablation from the recoloured pretraining).
    freeze_batch_norm: bool = False
    grad_clip: float = 5.0
    seed: int = 0
    threads: int = 0

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"mode is '{self.mode}', expected one of {', '.join(MODES)}")
        if not 0.0 < self.quantile <= 1.0:
            raise ValueError(f"quantile is {self.quantile}, expected in (0, 1]")
        if not self.sigma_px > 0.0:
            raise ValueError(f"sigma_px is {self.sigma_px}, expected > 0")
        if not 0.0 < self.relax_factor <= 1.0:
            raise ValueError(f"relax_factor is {self.relax_factor}, expected in (0, 1]")
        if self.pairs_per_batch < 1 or self.epochs < 1:
            raise ValueError(
                f"pairs_per_batch is {self.pairs_per_batch} and epochs {self.epochs}: "
                "expected at least 1"
            )

    @classmethod
    def from_dict(cls, values: dict[str, Any], source: str = "options") -> FinetuneOptions:
        return options_from_dict(cls, values, source)


@dataclass
class UnlabelledData:
    """Images (N, 224, 224, 3) uint8, the units Algorithm 1 draws (tuples of frame indices: pairs
    of neighbouring frames, or single photos), a name per image, and the true states in normalised
    coordinates where known (simulated sequences; for evaluation only)."""

    images: torch.Tensor
    units: list[tuple[int, ...]]
    names: list[str]
    truth: torch.Tensor | None = None

    def __len__(self) -> int:
        return len(self.images)


def load_sequences(path: str | pathlib.Path, limit: int | None = None) -> UnlabelledData:
    """A ``generate_dataset --kind dynamics`` file with images: every frame of every sequence,
    and the pairs (t, t + 1) within each. ``limit`` keeps the first sequences. Raises ValueError
    naming the file and the field when it is not one."""
    path = pathlib.Path(path)
    if not path.exists():
        raise ValueError(f"data file {path} does not exist")
    with h5py.File(path, "r") as f:
        if "images" not in f or "states" not in f:
            raise ValueError(f"data file {path} has no 'images' or no 'states' dataset")
        images, states = f["images"], f["states"]
        if images.ndim != 5 or images.shape[2:] != (IMAGE_SIZE, IMAGE_SIZE, 3):
            raise ValueError(
                f"data file {path}: images has shape {images.shape}, expected sequences "
                f"(N, T + 1, {IMAGE_SIZE}, {IMAGE_SIZE}, 3) (generate_dataset --kind dynamics "
                "without --no-images)"
            )
        count = len(images) if limit is None else min(limit, len(images))
        frames = images.shape[1]
        array = np.asarray(images[:count]).reshape(-1, IMAGE_SIZE, IMAGE_SIZE, 3)
        truth = np.asarray(states[:count], np.float32).reshape(-1, 65, 2)
        camera = TopDownCamera(float(f.attrs.get("camera_workspace_m", 1.0)), IMAGE_SIZE)
    units = [(s * frames + t, s * frames + t + 1) for s in range(count) for t in range(frames - 1)]
    names = [f"{path.stem}:{s}:{t}" for s in range(count) for t in range(frames)]
    return UnlabelledData(
        torch.from_numpy(array),
        units,
        names,
        camera.table_to_normalized(torch.from_numpy(truth)).float(),
    )


def photo_paths(folder: str | pathlib.Path) -> list[pathlib.Path]:
    """The photos of a folder like ../shared/data/real_ropes_mbest_s1 (images/imgN.jpg), in the
    order of N; any other images (png, jpg) of ``folder`` or ``folder/images`` by name."""
    folder = pathlib.Path(folder)
    if not folder.is_dir():
        raise ValueError(f"photo folder {folder} is not a folder")
    root = folder / "images" if (folder / "images").is_dir() else folder
    found = [p for p in root.iterdir() if p.suffix.lower() in (".jpg", ".jpeg", ".png")]
    if not found:
        raise ValueError(f"no .jpg or .png images in {root}")

    def key(p: pathlib.Path):
        digits = "".join(c for c in p.stem if c.isdigit())
        return (int(digits) if digits else -1, p.name)

    return sorted(found, key=key)


def split_photos(paths: list[pathlib.Path], part: str) -> list[pathlib.Path]:
    """``train``: four photos of every five (by position in the sorted list); ``heldout``: the
    fifth (positions 4, 9, 14, ...); ``all``: every photo."""
    if part == "all":
        return list(paths)
    if part not in ("train", "heldout"):
        raise ValueError(f"photo split is '{part}', expected train, heldout or all")
    return [p for i, p in enumerate(paths) if (i % 5 == 4) == (part == "heldout")]


def load_photos(paths: list[pathlib.Path]) -> UnlabelledData:
    """Photos of any size fitted to 224 x 224 as ``estimate_image`` fits them, one unit each."""
    images = []
    for path in paths:
        bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if bgr is None:
            raise ValueError(f"cannot read the image {path}")
        fitted, _ = fit_image(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
        images.append(fitted)
    return UnlabelledData(
        torch.from_numpy(np.stack(images)),
        [(i,) for i in range(len(images))],
        [str(p) for p in paths],
    )


def concatenate(parts: list[UnlabelledData]) -> UnlabelledData:
    """One data set of several; its truth only when every part has one."""
    if not parts:
        raise ValueError("no unlabelled data given")
    offsets = np.cumsum([0] + [len(p) for p in parts])
    units = [
        tuple(int(i + o) for i in u) for p, o in zip(parts, offsets, strict=False) for u in p.units
    ]
    truth = torch.cat([p.truth for p in parts]) if all(p.truth is not None for p in parts) else None
    return UnlabelledData(
        torch.cat([p.images for p in parts]),
        units,
        [n for p in parts for n in p.names],
        truth,
    )


_IMAGE_CAMERA = TopDownCamera(1.0, IMAGE_SIZE)  # the pixel rule only: it ignores the workspace


def to_pixels(points: torch.Tensor) -> torch.Tensor:
    """Normalised image coordinates -> pixels of the 224 x 224 image (TopDownCamera's rule)."""
    return _IMAGE_CAMERA.normalized_to_pixel(points)


def to_normalized(pixels: torch.Tensor) -> torch.Tensor:
    """Pixels of the 224 x 224 image -> normalised image coordinates (the inverse of to_pixels)."""
    return _IMAGE_CAMERA.pixel_to_normalized(pixels)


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
    (loss or None when nothing contributes, {"effective", "below", "temporal", "loss_sum"})."""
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
    }
    if not terms:
        return None, counts
    return torch.stack(terms).mean(), counts


def plot_finetune_history(history: list[dict[str, float]], path: pathlib.Path, title: str) -> None:
    """Effective samples, their mean image loss and the threshold per epoch (the threshold's
    relaxations show as stairs), and the validation RMS where there is one."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    epochs = [h["epoch"] for h in history]
    has_val = any("val_rms_m" in h for h in history)
    fig, ax = plt.subplots(1, 3 if has_val else 2, figsize=(14 if has_val else 10, 4))
    ax[0].step(epochs, [h["effective"] for h in history], where="mid", label="effective samples")
    ax[0].step(epochs, [h["below"] for h in history], where="mid", label="below the threshold")
    ax[0].set_xlabel("epoch")
    ax[0].set_ylabel("samples")
    ax[0].legend()
    ax[1].plot(
        epochs, [h["mean_effective_loss"] for h in history], "o-", label="mean L_i, effective"
    )
    ax[1].step(epochs, [h["threshold"] for h in history], where="post", label="threshold")
    ax[1].set_xlabel("epoch")
    ax[1].set_ylabel("L_i (per rendered rope pixel)")
    ax[1].legend()
    if has_val:
        ax[2].plot(epochs, [1000 * h.get("val_rms_m", float("nan")) for h in history], "o-")
        ax[2].set_xlabel("epoch")
        ax[2].set_ylabel("validation RMS against the truth (mm)")
    for a in ax:
        a.grid(alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def finetune_perception(
    model: PerceptionNet,
    model_config: dict[str, Any],
    options: FinetuneOptions,
    train: UnlabelledData,
    out_path: str | pathlib.Path,
    validation: UnlabelledData | None = None,
    workspace_m: float = 1.0,
    source: dict[str, Any] | None = None,
    resume: bool = True,
    progress: bool = True,
    log: Callable[[str], None] = print,
) -> list[dict[str, float]]:
    """Finetunes ``model`` (a pretrained perception network) on ``train`` with Algorithm 1,
    writing ``out_path`` after every epoch (resumed when it exists with the same config and
    options but for the number of epochs, which a resume may raise) and the curves beside it
    (.png). Returns the history."""
    out_path = pathlib.Path(out_path)
    if options.threads > 0:
        torch.set_num_threads(options.threads)
    torch.manual_seed(options.seed)
    if not train.units:
        raise ValueError("the training data has no units (no images?)")
    if options.mode == "curriculum_temporal" and not any(len(u) == 2 for u in train.units):
        log("finetune: no pairs in the training data: the temporal term never applies")
    optimizer = torch.optim.Adam(model.parameters(), lr=options.learning_rate)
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
        # The learning rate is constant, so more epochs continue a run rather than change it: the
        # epoch count is left out of what a resume must match.
        ignore=frozenset({"epochs"}),
    )
    if history:
        threshold = float(history[-1]["next_threshold"])
        initial_threshold = float(history[0]["initial_threshold"])
    else:
        before = image_losses(model, train.images, options)
        initial_threshold = float(torch.quantile(before, options.quantile))
        threshold = initial_threshold
        log(
            f"finetune: {len(train)} images in {len(train.units)} units; L_i before: median "
            f"{float(before.median()):.3f}, the {options.quantile:.0%} quantile "
            f"{initial_threshold:.3f} starts the threshold"
        )
    best_effective = max((h["effective"] for h in history), default=-1)
    stall = int(history[-1]["stall"]) if history else 0
    per_batch = options.pairs_per_batch
    steps = math.ceil(len(train.units) / per_batch)
    for epoch in range(start_epoch, options.epochs):
        model.train()
        if options.freeze_batch_norm:
            for module in model.modules():
                if isinstance(module, torch.nn.modules.batchnorm._BatchNorm):
                    module.eval()
        generator = torch.Generator().manual_seed(options.seed * 1000 + epoch)
        order = torch.randperm(len(train.units), generator=generator).tolist()
        totals = {"effective": 0, "below": 0, "temporal": 0, "loss_sum": 0.0}
        skipped_batches, began = 0, time.monotonic()
        bar = tqdm(
            range(steps),
            desc=f"finetune {epoch + 1}/{options.epochs}",
            disable=not progress,
            leave=False,
            mininterval=5.0,
        )
        for step in bar:
            if options.mode == "batch_norm":
                break
            units = [train.units[k] for k in order[step * per_batch : (step + 1) * per_batch]]
            frames = [i for u in units for i in u]
            images = train.images[frames]
            local, first = [], 0
            for u in units:
                local.append(tuple(range(first, first + len(u))))
                first += len(u)
            if options.augment:
                ops = torch.randint(8, (len(units),), generator=generator)
                dummy = torch.zeros(1, 1, 2)
                for u, op in zip(local, ops.tolist(), strict=True):
                    if op:
                        images[list(u)] = dihedral(images[list(u)], dummy, op)[0]
            points = model(normalize_images(images))
            losses = per_image_loss(images, points, options)
            objective, counts = batch_objective(
                losses, to_pixels(points), local, threshold, options
            )
            for key in totals:
                totals[key] += counts[key]
            if objective is None:
                skipped_batches += 1
                continue
            if not torch.isfinite(objective):
                raise FloatingPointError(
                    f"finetuning loss is {objective.item()} at epoch {epoch + 1}"
                )
            optimizer.zero_grad(set_to_none=True)
            objective.backward()
            if options.grad_clip > 0:
                torch.nn.utils.clip_grad_norm_(model.parameters(), options.grad_clip)
            optimizer.step()
            bar.set_postfix(effective=totals["effective"], threshold=f"{threshold:.3f}")
        if not options.freeze_batch_norm:
            calibration = torch.randperm(len(train), generator=generator)[:1600]
            recalibrate_batch_norm(model, train.images[calibration])
        entry: dict[str, float] = {
            "epoch": epoch + 1,
            "threshold": threshold,
            "initial_threshold": initial_threshold,
            "effective": totals["effective"],
            "below": totals["below"],
            "temporal": totals["temporal"],
            "mean_effective_loss": totals["loss_sum"] / max(1, totals["below"]),
            "skipped_batches": skipped_batches,
            "epoch_s": time.monotonic() - began,
        }
        if options.mode in ("curriculum", "curriculum_temporal"):
            if totals["effective"] > best_effective:
                best_effective, stall = totals["effective"], 0
            else:
                stall += 1
            if stall >= options.relax_patience:
                threshold, stall = relaxed(threshold, options.relax_factor), 0
        entry["next_threshold"] = threshold
        entry["stall"] = stall
        if validation is not None and len(validation):
            val_losses = image_losses(model, validation.images, options)
            entry["val_mean_image_loss"] = float(val_losses.mean())
            if validation.truth is not None:
                predicted = predict(model, validation.images)
                entry["val_rms_m"] = perception_metrics(predicted, validation.truth, workspace_m)[
                    "rms_m"
                ]
        history.append(entry)
        log(
            f"finetune epoch {epoch + 1}/{options.epochs}: {entry['effective']} effective samples "
            f"({entry['below']} below the threshold {entry['threshold']:.3f}, "
            f"{entry['temporal']} by their neighbour), mean L_i {entry['mean_effective_loss']:.3f}"
            + (
                f", validation RMS {1000 * entry['val_rms_m']:.1f} mm"
                if "val_rms_m" in entry
                else ""
            )
            + f" ({entry['epoch_s']:.0f} s)"
        )
        save_checkpoint(
            out_path,
            CHECKPOINT_KIND,
            model_config,
            model,
            {k: v for k, v in entry.items() if k.startswith("val_")},
            extra={
                "options": options_dict,
                "optimizer": optimizer.state_dict(),
                "history": history,
                "epoch": epoch + 1,
                "finetune": {
                    "source": source or {},
                    "train_images": len(train),
                    "train_units": len(train.units),
                },
            },
        )
        plot_finetune_history(history, out_path.with_suffix(".png"), f"finetune: {out_path.name}")
    return history


__all__ = [
    "MODES",
    "FinetuneOptions",
    "UnlabelledData",
    "batch_objective",
    "concatenate",
    "finetune_perception",
    "image_losses",
    "load_photos",
    "load_sequences",
    "per_image_loss",
    "photo_paths",
    "points_losses",
    "relaxed",
    "split_photos",
    "to_normalized",
    "to_pixels",
]
