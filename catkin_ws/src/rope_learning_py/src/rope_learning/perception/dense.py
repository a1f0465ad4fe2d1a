"""The dense coarse stage (model kind ``dense``): a small fully convolutional network (U-Net
shaped) whose outputs keep the image's layout, so that where a rope is and which way it runs are
read where they are instead of being regressed from a global summary.

Encoder: a 5 x 5 stride-2 stem (224 -> 112) and five blocks at 112, 56, 28, 14 and 7 cells; decoder:
four upsampling steps back to 112 cells, each joined with the encoder's map of that size. Two heads
(``dense_head``):

- ``trace`` (segment and trace): five maps at 112 x 112 cells: the rope's mask (logit), its end
  points (a heatmap, logit), the local direction of the rope as the doubled angle
  (cos 2 phi, sin 2 phi), which is the same for both directions along the rope and averages to
  a short vector where strands cross, and the place along the rope, s in [0, 1] from one end
  (logit; which end is 0 the network chooses per image: its loss takes the better of s and
  1 - s), which tells the strands of a crossing apart. ``rope_learning.perception.trace`` reads
  the 65 points from these maps: by sorting the mask's cells by their place, or by a walk from
  one end to the other resampled by arc length (config ``trace_decoder``).
- ``dsnt`` (dense coordinate heads): ``dsnt_points`` heatmaps at 56 x 56 cells, one per point
  of a subsampled chain, each read by a spatial soft-argmax (DSNT); the chain is interpolated to 65
  points. Trained with the direction-agnostic point loss.
- ``both``: the two heads on one network (their losses added, the DSNT one times
  ``dsnt_weight``), so that the trace maps' local geometry and the DSNT chain's global ordering
  can be read together (``trace_decoder`` "seeded").

Coordinates are the normalised image coordinates of the other kinds (``affine_grid`` with
``align_corners=False``: the centre of cell (i, j) of an n x n map is ((j + 0.5) 2 / n - 1,
(i + 0.5) 2 / n - 1)).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F  # noqa: N812 (torch's own spelling)

from rope_learning.perception.chains import (
    direction_agnostic_sq,
    interpolate_chain,
    orient_like,
    subsample,
)
from rope_learning.perception.model import cell_centres, pooled_blocks

#: Sums a tensor over the data-parallel processes that share a batch (see trace_loss).
BatchSum = Callable[[torch.Tensor], torch.Tensor]

DENSE_HEADS = ("trace", "dsnt", "both")

DENSE_PRESETS: dict[str, dict[str, Any]] = {
    # For two CPU cores: one convolution per block, batch norm.
    "cpu": {"widths": [16, 24, 48, 64, 96], "encoder_convs": [1, 1, 1, 1, 1], "decoder_convs": 1},
}

DENSE_COMMON: dict[str, Any] = {
    "dense_head": "trace",
    "dsnt_points": 17,
    # Trace targets, in cells of the 112 x 112 maps: the mask covers cells whose centre lies within
    # mask_radius of the rope's centre line; the end heatmap is a Gaussian of end_sigma.
    "mask_radius_cells": 0.9,
    "end_sigma_cells": 1.5,
    # Trace loss weights: mask, ends and direction (on the mask's cells).
    "mask_weight": 1.0,
    "end_weight": 1.0,
    "direction_weight": 1.0,
    "place_weight": 1.0,
    "dsnt_weight": 5.0,
    # How the trace head's maps become a chain: "place" (trace.decode_by_place: the mask's cells
    # sorted by their place along the rope), "walk" (trace.trace: a walk from end to end); with
    # the head "both" also "dsnt" (the DSNT chain alone) and "seeded" (the walk from the end where
    # the DSNT chain starts, kept where it reaches the other end with a plausible length, else
    # the DSNT chain).
    "trace_decoder": "place",
    # The mask's cells (probability above one half) per cell of the rope's length, for the walk's
    # estimate of the length: 1.75 for the training targets; a trained network's mask is wider
    # (measure it with eval_perception --measure-mask and set it with export_checkpoint).
    "mask_cells_per_length": 1.75,
}

TRACE_DECODERS = ("place", "walk", "dsnt", "seeded")

TRACE_CHANNELS = 5  # mask, ends, cos 2 phi, sin 2 phi, place along the rope


def _conv(cin: int, cout: int, kernel: int = 3, stride: int = 1) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(cin, cout, kernel, stride=stride, padding=kernel // 2, bias=False),
        nn.BatchNorm2d(cout),
        nn.ReLU(inplace=True),
    )


def _block(cin: int, cout: int, count: int) -> nn.Sequential:
    """``count`` convolutions; one is the plain :func:`_conv` (its weights' names as before)."""
    if count == 1:
        return _conv(cin, cout)
    return nn.Sequential(_conv(cin, cout), *(_conv(cout, cout) for _ in range(count - 1)))


class DenseNet(nn.Module):
    """Image (B, 3, 224, 224) -> 65 points (B, 65, 2), normalised; :meth:`maps` gives the head's
    raw maps for the loss."""

    def __init__(self, config: dict[str, Any]):
        super().__init__()
        self.config = dict(config)
        self.kind = config["kind"]
        self.head = config["dense_head"]
        if self.head not in DENSE_HEADS:
            raise ValueError(f"dense_head is {self.head!r}, expected one of {list(DENSE_HEADS)}")
        if config["trace_decoder"] not in TRACE_DECODERS:
            raise ValueError(
                f"trace_decoder is {config['trace_decoder']!r}, expected one of "
                f"{list(TRACE_DECODERS)}"
            )
        if config["trace_decoder"] in ("dsnt", "seeded") and self.head != "both":
            raise ValueError(
                f"trace_decoder {config['trace_decoder']!r} needs dense_head 'both', not "
                f"{self.head!r}"
            )
        widths = list(config["widths"])
        if len(widths) != 5:
            raise ValueError(f"widths {widths} must have 5 entries (blocks)")
        encoder_convs = list(config["encoder_convs"])
        if len(encoder_convs) != 5 or min(encoder_convs) < 1:
            raise ValueError(f"encoder_convs {encoder_convs} must be 5 counts of at least 1")
        self.stem = _conv(3, widths[0], 5, 2)
        self.encoder = nn.ModuleList(
            _block(widths[max(i - 1, 0)], widths[i], encoder_convs[i]) for i in range(len(widths))
        )
        convs = int(config["decoder_convs"])
        self.decoder = nn.ModuleList()
        for i in range(3, -1, -1):  # 7 -> 14 -> 28 -> 56 -> 112
            layers = [_conv(widths[i + 1] + widths[i], widths[i])]
            layers += [_conv(widths[i], widths[i]) for _ in range(convs - 1)]
            self.decoder.append(nn.Sequential(*layers))
        if self.head in ("trace", "both"):
            self.out = nn.Conv2d(widths[0], TRACE_CHANNELS, 1)
        if self.head in ("dsnt", "both"):
            self.dsnt_out = nn.Conv2d(widths[1], int(config["dsnt_points"]), 1)
        # trace.TraceOptions for the walk; set by a user who wants others than the config's.
        from rope_learning.perception.trace import TraceOptions

        self.tracer: Any = TraceOptions(
            mask_cells_per_length=float(config["mask_cells_per_length"])
        )

    def maps(self, image: torch.Tensor) -> torch.Tensor | tuple[torch.Tensor, torch.Tensor]:
        """The head's maps: trace (B, 5, 112, 112) logits/values; dsnt (B, K, 56, 56) logits;
        both: the two as a tuple."""
        if self.stem[0].weight.is_contiguous(memory_format=torch.channels_last):
            image = image.contiguous(memory_format=torch.channels_last)
        skips = pooled_blocks(self.stem(image), self.encoder)
        x = skips[-1]
        for step, block in enumerate(self.decoder):
            skip = skips[3 - step]
            x = F.interpolate(x, size=skip.shape[-2:], mode="bilinear", align_corners=False)
            x = block(torch.cat([x, skip], 1))
            if step == 2 and self.head != "trace":
                heatmaps = self.dsnt_out(x)
                if self.head == "dsnt":
                    return heatmaps
        trace_maps = self.out(x)
        return (trace_maps, heatmaps) if self.head == "both" else trace_maps

    def forward(
        self, image: torch.Tensor, coarse: torch.Tensor | None = None, passes: int = 1
    ) -> torch.Tensor:
        """The 65 points; ``coarse`` (B, n, 2), a chain near the rope (the tracking mode), picks
        the end to start from and the ordering; ``passes`` is accepted for the interface of the
        other kinds (one pass is all this kind does)."""
        if passes < 1:
            raise ValueError(f"passes is {passes}, expected at least 1")
        maps = self.maps(image)
        coarse = None if coarse is None else coarse.detach().cpu()  # the trace runs on the CPU
        prior = None
        if self.head != "trace":
            heatmaps = maps[1] if self.head == "both" else maps
            prior = interpolate_chain(soft_argmax(heatmaps), 65).detach().cpu()
            if self.head == "dsnt" or self.config["trace_decoder"] == "dsnt":
                if coarse is None:
                    return prior
                return orient_like(interpolate_chain(coarse.to(prior), 65), prior)
            maps = maps[0]
        from rope_learning.perception.trace import trace_maps

        return trace_maps(
            trace_probabilities(maps), coarse, self.tracer, self.config["trace_decoder"], prior
        )


def trace_probabilities(maps: torch.Tensor) -> np.ndarray:
    """Trace head maps -> float32 (B, 5, H, W): mask and end probabilities, the direction field,
    the place along the rope."""
    probabilities = torch.cat(
        [torch.sigmoid(maps[:, :2]), maps[:, 2:4], torch.sigmoid(maps[:, 4:5])], 1
    )
    return probabilities.detach().float().cpu().numpy()


def soft_argmax(logits: torch.Tensor) -> torch.Tensor:
    """DSNT: the expected position (B, K, 2), normalised (x, y), under the spatial softmax of each
    of K maps (B, K, H, W)."""
    batch, k, height, width = logits.shape
    weights = torch.softmax(logits.reshape(batch, k, -1).float(), -1).reshape(
        batch, k, height, width
    )
    xs, ys = cell_centres(height, width, weights)
    x = (weights.sum(-2) * xs).sum(-1)
    y = (weights.sum(-1) * ys).sum(-1)
    return torch.stack([x, y], -1)


@torch.no_grad()
def trace_targets(
    points: torch.Tensor, cells: int, mask_radius: float, end_sigma: float
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """For chains (B, N, 2), normalised, on a ``cells`` x ``cells`` map: the mask (B, H, W) of
    cells within ``mask_radius`` cells of the centre line, the end heatmap (B, H, W) (the larger of
    two Gaussians of ``end_sigma`` cells at the chain's ends), the direction target (B, 2, H, W):
    the mean doubled-angle vector over the centre line's samples within the mask radius (short
    where strands of different directions cross), the place along the rope (B, H, W) (the mean arc
    parameter of those samples, 0 at the chain's first point, 1 at its last) and where it is
    defined (B, H, W) (on the mask, and only one stretch of the rope near the cell: the samples'
    parameters span less than 0.05).

    The centre line is sampled every quarter cell; each sample marks the cells of a stencil
    around it, so the cost grows with the rope's length, not with the map's area."""
    batch, n, _ = points.shape
    cell = 2.0 / cells
    along = points[:, 1:] - points[:, :-1]  # (B, S, 2)
    per_segment = int(torch.ceil(along.norm(dim=-1).max() / (0.25 * cell)).clamp_min(1))
    t = (torch.arange(per_segment, dtype=points.dtype, device=points.device) + 0.5) / per_segment
    samples = (points[:, :-1, None] + t[None, None, :, None] * along[:, :, None]).reshape(
        batch, -1, 2
    )
    angle = torch.atan2(along[..., 1], along[..., 0])
    doubled = torch.stack([torch.cos(2 * angle), torch.sin(2 * angle)], -1)
    doubled = doubled[:, :, None].expand(-1, -1, per_segment, -1).reshape(batch, -1, 2)
    place = (
        (
            (torch.arange(n - 1, dtype=points.dtype, device=points.device)[:, None] + t[None, :])
            / (n - 1)
        )
        .reshape(1, -1)
        .expand(batch, -1)
    )
    centre = (samples + 1.0) / cell - 0.5  # continuous cell coordinates (x, y)
    reach = int(np.ceil(mask_radius))
    offsets = torch.arange(-reach, reach + 1, device=points.device)
    oy, ox = torch.meshgrid(offsets, offsets, indexing="ij")
    base = torch.round(centre)
    cx = base[..., 0, None] + ox.reshape(-1)  # (B, M, K)
    cy = base[..., 1, None] + oy.reshape(-1)
    d2 = (cx - centre[..., 0, None]) ** 2 + (cy - centre[..., 1, None]) ** 2
    valid = (d2 < mask_radius**2) & (cx >= 0) & (cx < cells) & (cy >= 0) & (cy < cells)
    flat = (cy.clamp(0, cells - 1) * cells + cx.clamp(0, cells - 1)).long()
    flat = flat + (torch.arange(batch, device=points.device) * cells * cells)[:, None, None]
    weight = valid.to(points.dtype)
    size = batch * cells * cells
    count = torch.zeros(size, dtype=points.dtype, device=points.device)
    count.index_add_(0, flat.reshape(-1), weight.reshape(-1))
    direction = torch.zeros(size, 2, dtype=points.dtype, device=points.device)
    direction.index_add_(
        0, flat.reshape(-1), (weight[..., None] * doubled[:, :, None]).reshape(-1, 2)
    )
    direction = direction / count.clamp_min(1.0)[:, None]
    index = flat.reshape(-1)
    place_k = place[..., None].expand_as(weight).reshape(-1)
    valid_k = valid.reshape(-1)
    place_sum = torch.zeros(size, dtype=points.dtype, device=points.device)
    place_sum.index_add_(0, index, place_k * weight.reshape(-1))
    low = torch.full((size,), 2.0, dtype=points.dtype, device=points.device)
    high = torch.full((size,), -1.0, dtype=points.dtype, device=points.device)
    low.scatter_reduce_(0, index[valid_k], place_k[valid_k], "amin")
    high.scatter_reduce_(0, index[valid_k], place_k[valid_k], "amax")
    mean_place = place_sum / count.clamp_min(1.0)
    single = (count > 0) & (high - low < 0.05)
    xs, ys = cell_centres(cells, cells, points)
    grid = torch.stack([xs[None, :].expand(cells, cells), ys[:, None].expand(cells, cells)], -1)
    ends = points[:, [0, -1]]  # (B, 2, 2)
    e2 = ((grid.reshape(1, -1, 1, 2) - ends[:, None]) ** 2).sum(-1)  # (B, cells^2, 2)
    heat = torch.exp(-e2.min(-1).values / (2 * (end_sigma * cell) ** 2))
    shape = (batch, cells, cells)
    return (
        (count > 0).reshape(shape),
        heat.reshape(shape),
        direction.reshape(batch, cells, cells, 2).permute(0, 3, 1, 2),
        mean_place.reshape(shape),
        single.reshape(shape),
    )


def dense_loss(
    model: DenseNet, maps: torch.Tensor, points: torch.Tensor, batch_sum: BatchSum | None = None
) -> torch.Tensor:
    """The training loss of a dense model's maps against the true chains (B, 65, 2).
    ``batch_sum``: see :func:`trace_loss`."""
    config = model.config
    if model.head == "dsnt":
        return dsnt_loss(maps, points)
    if model.head == "both":
        maps, heatmaps = maps
        return trace_loss(config, maps, points, batch_sum) + config["dsnt_weight"] * dsnt_loss(
            heatmaps, points
        )
    return trace_loss(config, maps, points, batch_sum)


def dsnt_loss(heatmaps: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
    """The direction-agnostic mean squared error of the soft-argmax points (normalised units)."""
    k = heatmaps.shape[1]
    return direction_agnostic_sq(soft_argmax(heatmaps), subsample_any(points, k)).mean()


def trace_loss(
    config: dict[str, Any],
    maps: torch.Tensor,
    points: torch.Tensor,
    batch_sum: BatchSum | None = None,
) -> torch.Tensor:
    """The trace maps' loss: mask and end cross-entropy, direction and place errors.

    Two of its terms are normalised over the whole batch (the rope's share of the cells weights
    the mask's positives, and the direction error is a mean over the rope's cells). When a
    data-parallel process holds only some rows of the batch, ``batch_sum`` sums a tensor over the
    processes, so that these terms are the whole batch's and the loss, averaged over the
    processes with their rows' weights, is the loss of the whole batch."""
    mask, heat, direction, place, single = trace_targets(
        points, maps.shape[-1], config["mask_radius_cells"], config["end_sigma_cells"]
    )
    mask_f = mask.to(maps.dtype)
    rope_cells = mask_f.sum()
    if batch_sum is None:
        share = float(mask_f.mean().clamp(1e-4, 0.5))  # of the cells on the rope
    else:
        rows = len(maps)
        totals = batch_sum(torch.stack([rope_cells.detach(), rope_cells.new_tensor(rows)]))
        share = float((totals[0] / (totals[1] * mask_f[0].numel())).clamp(1e-4, 0.5))
        rope_cells = totals[0] / totals[1] * rows  # this process's part of the batch's cells
    mask_loss = F.binary_cross_entropy_with_logits(
        maps[:, 0], mask_f, pos_weight=torch.tensor(min(20.0, (1 - share) / share))
    )
    end_loss = F.binary_cross_entropy_with_logits(maps[:, 1], heat, pos_weight=torch.tensor(20.0))
    direction_error = ((maps[:, 2:4] - direction) ** 2).sum(1) * mask_f
    direction_loss = direction_error.sum() / rope_cells.clamp_min(1.0)
    single_f = single.to(maps.dtype)
    predicted = torch.sigmoid(maps[:, 4])
    cells = single_f.sum((1, 2)).clamp_min(1.0)
    forward = ((predicted - place).abs() * single_f).sum((1, 2)) / cells
    backward = ((predicted - (1 - place)).abs() * single_f).sum((1, 2)) / cells
    place_loss = torch.minimum(forward, backward).mean()
    return (
        config["mask_weight"] * mask_loss
        + config["end_weight"] * end_loss
        + config["direction_weight"] * direction_loss
        + config["place_weight"] * place_loss
    )


def subsample_any(points: torch.Tensor, count: int) -> torch.Tensor:
    """A chain subsampled to ``count`` points (every k-th where 64 divides, else interpolated)."""
    if (points.shape[1] - 1) % (count - 1) == 0:
        return subsample(points, count)
    return interpolate_chain(points, count)


@torch.no_grad()
def measure_mask_cells_per_length(
    model: DenseNet, images: torch.Tensor, points: torch.Tensor, batch_size: int = 50
) -> float:
    """The median over images (uint8 (N, 224, 224, 3), true chains (N, 65, 2)) of the trace
    mask's cells above one half per cell of the true rope's length: the model's own value of the
    config key ``mask_cells_per_length``."""
    if model.head == "dsnt":
        raise ValueError("a dsnt model has no trace mask to measure")
    from rope_learning.perception.model import normalize_images

    was_training = model.training
    model.eval()
    ratios = []
    device = next(model.parameters()).device
    for first in range(0, len(images), batch_size):
        maps = model.maps(normalize_images(images[first : first + batch_size].to(device)))
        maps = maps[0] if model.head == "both" else maps
        cells = (torch.sigmoid(maps[:, 0]) > 0.5).sum((1, 2)).float().cpu()
        chain = points[first : first + batch_size]
        length = (chain[:, 1:] - chain[:, :-1]).norm(dim=-1).sum(-1) * maps.shape[-1] / 2
        ratios.append(cells / length.clamp_min(1e-6))
    model.train(was_training)
    return float(torch.cat(ratios).median())
