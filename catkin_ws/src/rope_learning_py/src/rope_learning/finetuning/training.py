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

import math
import pathlib
import time
from collections.abc import Callable
from typing import Any

import torch

from rope_learning.finetuning.data import UnlabelledData, to_pixels
from rope_learning.finetuning.objective import (
    batch_objective,
    image_losses,
    per_image_loss,
    relaxed,
)
from rope_learning.finetuning.options import FinetuneOptions
from rope_learning.perception.data import dihedral
from rope_learning.perception.inference import CHECKPOINT_KIND, predict
from rope_learning.perception.metrics import perception_metrics
from rope_learning.perception.model import PerceptionNet, normalize_images
from rope_learning.perception.training import recalibrate_batch_norm
from rope_learning.training import distributed
from rope_learning.training.curves import curve_figure, epochs_of, save_curves
from rope_learning.training.fit import FitRun, progress_bar


def plot_finetune_history(history: list[dict[str, float]], path: pathlib.Path, title: str) -> None:
    """Effective samples, their mean image loss and the threshold per epoch (the threshold's
    relaxations show as stairs), and the validation RMS where there is one."""
    epochs = epochs_of(history)
    has_val = any("val_rms_m" in h for h in history)
    fig, ax = curve_figure(3 if has_val else 2, (14, 4) if has_val else (10, 4))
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
    save_curves(fig, ax, path, title)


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
    world: distributed.World | None = None,
) -> list[dict[str, float]]:
    """Finetunes ``model`` (a pretrained perception network) on ``train`` with Algorithm 1,
    writing ``out_path`` after every epoch (resumed when it exists with the same config and
    options but for the number of epochs, which a resume may raise) and the curves beside it
    (.png). Returns the history.

    Under torchrun (``world``, by default the one ``distributed.setup`` joined) each process
    takes its units (``rank::size``) of every batch of ``pairs_per_batch`` units, the batch's
    loss is the mean of all the processes' contributions, and rank 0 sets the starting
    threshold, validates and writes; see ``rope_learning.training.distributed``."""
    out_path = pathlib.Path(out_path)
    world = world or distributed.current()
    log, progress = world.log(log), progress and world.main
    if options.threads > 0:
        torch.set_num_threads(options.threads)
    torch.manual_seed(options.seed)
    if not train.units:
        raise ValueError("the training data has no units (no images?)")
    if options.mode == "curriculum_temporal" and not any(len(u) == 2 for u in train.units):
        log("finetune: no pairs in the training data: the temporal term never applies")
    optimizer = torch.optim.Adam(model.parameters(), lr=options.learning_rate)
    # The learning rate is constant, so more epochs continue a run rather than change it: the epoch
    # count is left out of what a resume must match.
    run = FitRun(
        out_path,
        CHECKPOINT_KIND,
        model_config,
        options,
        model,
        optimizer,
        log,
        resume=resume,
        ignore=frozenset({"epochs"}),
    )
    history = run.history
    if history:
        threshold = float(history[-1]["next_threshold"])
        initial_threshold = float(history[0]["initial_threshold"])
    else:
        initial_threshold = None
        if world.main:
            before = image_losses(model, train.images, options)
            initial_threshold = float(torch.quantile(before, options.quantile))
            log(
                f"finetune: {len(train)} images in {len(train.units)} units; L_i before: median "
                f"{float(before.median()):.3f}, the {options.quantile:.0%} quantile "
                f"{initial_threshold:.3f} starts the threshold"
            )
        initial_threshold = world.broadcast(initial_threshold)
        threshold = initial_threshold
    curriculum = {
        "threshold": threshold,
        "best_effective": max((h["effective"] for h in history), default=-1),
        "stall": int(history[-1]["stall"]) if history else 0,
    }
    per_batch = options.pairs_per_batch
    steps = math.ceil(len(train.units) / per_batch)
    net = world.wrap(model, unused_parameters=bool(model_config.get("aux_head")))

    def train_epoch(epoch: int, generator: torch.Generator) -> dict[str, Any]:
        threshold = curriculum["threshold"]
        model.train()
        if options.freeze_batch_norm:
            for module in model.modules():
                if isinstance(module, torch.nn.modules.batchnorm._BatchNorm):
                    module.eval()
        order = torch.randperm(len(train.units), generator=generator).tolist()
        totals = {"effective": 0, "below": 0, "temporal": 0, "loss_sum": 0.0, "terms": 0}
        skipped_batches, began = 0, time.monotonic()
        bar = progress_bar(steps, f"finetune {epoch + 1}/{options.epochs}", progress)
        for step in bar:
            if options.mode == "batch_norm":
                break
            units = [train.units[k] for k in order[step * per_batch : (step + 1) * per_batch]]
            if len(units) < world.size:
                break  # a last batch too small to give every process a unit
            ops = torch.randint(8, (len(units),), generator=generator) if options.augment else None
            units = world.part(units)
            ops = world.part(ops) if ops is not None else None
            frames = [i for u in units for i in u]
            images = train.images[frames]
            local, first = [], 0
            for u in units:
                local.append(tuple(range(first, first + len(u))))
                first += len(u)
            if ops is not None:
                dummy = torch.zeros(1, 1, 2)
                for u, op in zip(local, ops.tolist(), strict=True):
                    if op:
                        images[list(u)] = dihedral(images[list(u)], dummy, op)[0]
            points = net(normalize_images(images))
            losses = per_image_loss(images, points, options)
            objective, counts = batch_objective(
                losses, to_pixels(points), local, threshold, options
            )
            for key in totals:
                totals[key] += counts[key]
            terms = counts["terms"]
            all_terms = world.sum([terms])[0] if world.active else terms
            if all_terms == 0:
                skipped_batches += 1
                continue
            if objective is None:  # others contribute: take part in the gradients' average
                objective = points.sum() * 0.0
            elif world.active:
                objective = objective * world.share(terms, int(all_terms))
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
        if world.active:  # the epoch's counts over all the processes
            summed = world.sum(list(totals.values()))
            totals.update(
                {key: type(totals[key])(v) for key, v in zip(list(totals), summed, strict=True)}
            )
        if not options.freeze_batch_norm:
            calibration = torch.randperm(len(train), generator=generator)[:1600]
            recalibrate_batch_norm(model, train.images[calibration])
        entry: dict[str, Any] = {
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
            if totals["effective"] > curriculum["best_effective"]:
                curriculum["best_effective"], curriculum["stall"] = totals["effective"], 0
            else:
                curriculum["stall"] += 1
            if curriculum["stall"] >= options.relax_patience:
                curriculum["threshold"] = relaxed(threshold, options.relax_factor)
                curriculum["stall"] = 0
        entry["next_threshold"] = curriculum["threshold"]
        entry["stall"] = curriculum["stall"]
        if world.main and validation is not None and len(validation):
            val_losses = image_losses(model, validation.images, options)
            entry["val_mean_image_loss"] = float(val_losses.mean())
            if validation.truth is not None:
                predicted = predict(model, validation.images)
                entry["val_rms_m"] = perception_metrics(predicted, validation.truth, workspace_m)[
                    "rms_m"
                ]
        return entry

    def describe(entry: dict[str, Any]) -> str:
        return (
            f"finetune epoch {entry['epoch']}/{options.epochs}: {entry['effective']} effective "
            f"samples ({entry['below']} below the threshold {entry['threshold']:.3f}, "
            f"{entry['temporal']} by their neighbour), mean L_i {entry['mean_effective_loss']:.3f}"
            + (
                f", validation RMS {1000 * entry['val_rms_m']:.1f} mm"
                if "val_rms_m" in entry
                else ""
            )
            + f" ({entry['epoch_s']:.0f} s)"
        )

    finetune_record = {
        "source": source or {},
        "train_images": len(train),
        "train_units": len(train.units),
    }
    history = run.fit(
        train_epoch,
        describe,
        lambda history, path: plot_finetune_history(history, path, f"finetune: {out_path.name}"),
        lambda: {"finetune": finetune_record},
        checkpoint_metrics=lambda entry: {k: v for k, v in entry.items() if k.startswith("val_")},
    )
    return history
