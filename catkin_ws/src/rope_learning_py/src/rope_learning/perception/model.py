"""The perception networks (paper Sec. III-A, Appendix I): a VGG16-shaped backbone with either the
coarse-to-fine spatial-transformer head or the direct-regression baseline head.

Coordinates are the normalised image coordinates of ``rope_common.topdown_camera`` ((x, y) in
[-1, 1], ``affine_grid`` with ``align_corners=False``), for the image and every feature map alike.

Coarse to fine: the coarse head regresses 9 points (8 segments) from the last block's features.
Refinement step i = 1, 2, 3 crops, for each of the 8 * 2^(i-1) segments, a square region from the
last convolution of block 5 - i with a spatial transformer and resamples it to 7 x 7; one fully
connected network per step (shared by the segments) predicts the segment's start, middle and end
point in the region's coordinates, as offsets from where the segment puts them. Back in image
coordinates, each end point and the next segment's start point are averaged and the middle points
kept: 9 -> 17 -> 33 -> 65 points.

Region rule: the square is centred on the segment's midpoint and turned with it (the region's x
axis runs from the segment's start to its end), with side max(``region_scale`` * segment length,
``region_min_side``) in normalised units; the head therefore sees every segment the same way up.
"""

from __future__ import annotations

import copy
from typing import Any

import torch
from torch import nn
from torch.nn import functional as F  # noqa: N812 (torch's own spelling)

from rope_learning.perception.chains import subsample

KINDS = ("coarse_to_fine", "direct", "dense")


NUM_POINTS = 65


COARSE_POINTS = 9


REFINE_STEPS = 3


CROP = 7


PRESETS: dict[str, dict[str, Any]] = {
    # VGG16: 2, 2, 3, 3, 3 convolutions of 64 ... 512 channels, no batch norm (so that VGG16
    # weights can be loaded with --backbone-weights), the layer sizes of the paper.
    "paper": {
        "widths": [64, 128, 256, 512, 512],
        "convs": [2, 2, 3, 3, 3],
        "stem_stride": 1,
        "batch_norm": False,
        "coarse_hidden": [1024, 1024, 256],
        "refine_hidden": [1024, 256],
        "direct_hidden": [1024, 1024, 256],
    },
    # For two CPU cores: a strided 5 x 5 stem, one convolution per block, narrow widths, smaller
    # fully connected layers, batch norm to train from scratch in few epochs.
    "cpu": {
        "widths": [16, 32, 64, 96, 128],
        "convs": [1, 1, 1, 1, 1],
        "stem_stride": 2,
        "batch_norm": True,
        "coarse_hidden": [512, 256],
        "refine_hidden": [256, 128],
        "direct_hidden": [512, 256],
    },
}


COMMON = {
    "region_scale": 2.5,
    "region_min_side": 0.12,
    "freeze_backbone": False,
    "coord_channels": False,
    "head_batch_norm": False,
    # The side of the grid block 5 is max-pooled to for the coarse (or direct) head: 7 as VGG16,
    # at most block 5's own side (14 for the paper preset at 224 x 224, 7 for the cpu preset).
    "head_pool": CROP,
    # A 1 x 1 convolution on block 3 predicting, per cell, whether the rope passes through it and
    # where along the rope (training only: aux_loss, training option aux_weight); unused at
    # inference.
    "aux_head": False,
}


def perception_config(kind: str, preset: str, **overrides: Any) -> dict[str, Any]:
    """The full config of a model: its kind, the preset's layers and the region rule."""
    if kind not in KINDS:
        raise ValueError(f"model kind is {kind!r}, expected one of {list(KINDS)}")
    if kind == "dense":
        from rope_learning.perception.dense import DENSE_COMMON, DENSE_PRESETS

        presets, common = DENSE_PRESETS, DENSE_COMMON
    else:
        presets, common = PRESETS, COMMON
    if preset not in presets:
        raise ValueError(f"preset is {preset!r}, expected one of {sorted(presets)}")
    config = {"kind": kind, "preset": preset, **copy.deepcopy(presets[preset]), **common}
    unknown = sorted(set(overrides) - set(config))
    if unknown:
        raise ValueError(f"unknown perception config key(s) {unknown}; known: {sorted(config)}")
    config.update(overrides)
    return config


def _mlp(sizes: list[int], batch_norm: bool = False) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i in range(len(sizes) - 1):
        hidden = i < len(sizes) - 2
        layers.append(nn.Linear(sizes[i], sizes[i + 1], bias=not (hidden and batch_norm)))
        if hidden:
            if batch_norm:
                layers.append(nn.BatchNorm1d(sizes[i + 1]))
            layers.append(nn.ReLU(inplace=True))
    return nn.Sequential(*layers)


class Backbone(nn.Module):
    """Five blocks of 3 x 3 convolutions, each but the first after a 2 x 2 max pool (the first
    after the stem's stride, if any); returns the last convolution of every block and block 5 max
    pooled to ``head_pool`` x ``head_pool`` (7: VGG16's 2 x 2 pool at 224 x 224)."""

    def __init__(
        self,
        widths: list[int],
        convs: list[int],
        stem_stride: int,
        batch_norm: bool,
        coord_channels: bool = False,
        head_pool: int = CROP,
    ):
        super().__init__()
        self.head_pool = head_pool
        if len(widths) != 5 or len(convs) != 5:
            raise ValueError(f"widths {widths} and convs {convs} must have 5 entries (blocks)")
        self.coord_channels = coord_channels
        self.stem = None
        channels = 5 if coord_channels else 3
        if stem_stride > 1:
            self.stem = nn.Sequential(
                nn.Conv2d(
                    channels, widths[0], 5, stride=stem_stride, padding=2, bias=not batch_norm
                ),
                *([nn.BatchNorm2d(widths[0])] if batch_norm else []),
                nn.ReLU(inplace=True),
            )
            channels = widths[0]
        self.blocks = nn.ModuleList()
        for width, count in zip(widths, convs, strict=False):
            layers: list[nn.Module] = []
            for _ in range(count):
                layers.append(nn.Conv2d(channels, width, 3, padding=1, bias=not batch_norm))
                if batch_norm:
                    layers.append(nn.BatchNorm2d(width))
                layers.append(nn.ReLU(inplace=True))
                channels = width
            self.blocks.append(nn.Sequential(*layers))

    def forward(self, image: torch.Tensor) -> tuple[list[torch.Tensor], torch.Tensor]:
        if self.coord_channels:
            image = torch.cat([image, _coordinates(image)], 1)
        x = self.stem(image) if self.stem is not None else image
        features = pooled_blocks(x, self.blocks)
        x = features[-1]
        if x.shape[-1] < self.head_pool or x.shape[-2] < self.head_pool:
            raise ValueError(
                f"head_pool {self.head_pool} is larger than block 5's "
                f"{x.shape[-2]} x {x.shape[-1]} grid: it would repeat values, not add any"
            )
        return features, F.adaptive_max_pool2d(x, self.head_pool)

    def conv_layers(self) -> list[nn.Conv2d]:
        return [m for m in self.modules() if isinstance(m, nn.Conv2d)]


def pooled_blocks(x: torch.Tensor, blocks: nn.ModuleList) -> list[torch.Tensor]:
    """Runs ``blocks`` in turn, each but the first after a 2 x 2 max pool; every block's output."""
    outputs = []
    for i, block in enumerate(blocks):
        if i > 0:
            x = F.max_pool2d(x, 2)
        x = block(x)
        outputs.append(x)
    return outputs


def cell_centres(height: int, width: int, like: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The normalised x (W,) and y (H,) of the cell centres of an H x W map (``like``'s device
    and dtype)."""
    xs = (torch.arange(width, device=like.device, dtype=like.dtype) * 2 + 1) / width - 1
    ys = (torch.arange(height, device=like.device, dtype=like.dtype) * 2 + 1) / height - 1
    return xs, ys


def _coordinates(image: torch.Tensor) -> torch.Tensor:
    """The normalised x and y of every pixel (B, 2, H, W) (CoordConv)."""
    batch, _, height, width = image.shape
    xs, ys = cell_centres(height, width, image)
    grid = torch.stack([xs[None, :].expand(height, width), ys[:, None].expand(height, width)])
    return grid[None].expand(batch, -1, -1, -1)


def normalize_images(images: torch.Tensor) -> torch.Tensor:
    """uint8 (B, H, W, 3) or float (B, 3, H, W) in [0, 1] -> float (B, 3, H, W) centred."""
    if images.dtype == torch.uint8:
        images = images.permute(0, 3, 1, 2).float() / 255.0
    return (images - 0.5) / 0.25


def region_frames(
    points: torch.Tensor, scale: float, min_side: float
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """For the segments of a chain (B, n + 1, 2): their regions' centres (B, n, 2), half sides
    (B, n) and unit x axes (B, n, 2) (start -> end; +x for a segment of zero length)."""
    start, end = points[:, :-1], points[:, 1:]
    centre = 0.5 * (start + end)
    along = end - start
    length = along.norm(dim=-1)
    fallback = torch.zeros_like(along)
    fallback[..., 0] = 1.0
    axis = torch.where(
        length[..., None] > 1e-6, along / length.clamp_min(1e-6)[..., None], fallback
    )
    half = 0.5 * torch.clamp(scale * length, min=min_side)
    return centre, half, axis


def region_to_image(
    local: torch.Tensor, centre: torch.Tensor, half: torch.Tensor, axis: torch.Tensor
) -> torch.Tensor:
    """Region coordinates (..., k, 2) of regions (..., centre, half side, x axis) -> image."""
    normal = torch.stack([-axis[..., 1], axis[..., 0]], -1)
    a, b = local[..., 0:1], local[..., 1:2]
    return centre[..., None, :] + half[..., None, None] * (
        a * axis[..., None, :] + b * normal[..., None, :]
    )


def image_to_region(
    points: torch.Tensor, centre: torch.Tensor, half: torch.Tensor, axis: torch.Tensor
) -> torch.Tensor:
    """The inverse of :func:`region_to_image`."""
    normal = torch.stack([-axis[..., 1], axis[..., 0]], -1)
    rel = (points - centre[..., None, :]) / half[..., None, None]
    return torch.stack(
        [(rel * axis[..., None, :]).sum(-1), (rel * normal[..., None, :]).sum(-1)], -1
    )


def crop_regions(
    features: torch.Tensor, centre: torch.Tensor, half: torch.Tensor, axis: torch.Tensor
) -> torch.Tensor:
    """Spatial-transformer crops (B, n, C, 7, 7) of regions (B, n) from features (B, C, H, W)."""
    batch, n = centre.shape[:2]
    normal = torch.stack([-axis[..., 1], axis[..., 0]], -1)
    theta = torch.stack(
        [
            torch.stack([half * axis[..., 0], half * normal[..., 0], centre[..., 0]], -1),
            torch.stack([half * axis[..., 1], half * normal[..., 1], centre[..., 1]], -1),
        ],
        -2,
    )  # (B, n, 2, 3): region (a, b, 1) -> image
    grid = F.affine_grid(
        theta.reshape(batch * n, 2, 3), [batch * n, 1, CROP, CROP], align_corners=False
    )
    # All regions of one image sampled in one call: their grids stacked along the height.
    grid = grid.reshape(batch, n * CROP, CROP, 2)
    crops = F.grid_sample(
        features, grid, mode="bilinear", padding_mode="zeros", align_corners=False
    )
    channels = features.shape[1]
    return crops.reshape(batch, channels, n, CROP, CROP).permute(0, 2, 1, 3, 4)


def merge_segments(start: torch.Tensor, middle: torch.Tensor, end: torch.Tensor) -> torch.Tensor:
    """Per segment start, middle and end points (B, n, 2) -> the 2n + 1 points of the finer chain:
    each end point averaged with the next segment's start, the middle points kept."""
    batch, n, _ = start.shape
    joints = torch.cat([start[:, :1], 0.5 * (end[:, :-1] + start[:, 1:]), end[:, -1:]], 1)
    out = torch.empty(batch, 2 * n + 1, 2, dtype=start.dtype, device=start.device)
    out[:, 0::2] = joints
    out[:, 1::2] = middle
    return out


class PerceptionNet(nn.Module):
    """Image (B, 3, 224, 224) -> 65 points (B, 65, 2) in normalised image coordinates; in
    training, :meth:`levels` gives every level (9, 17, 33, 65 points) for the loss."""

    def __init__(self, config: dict[str, Any]):
        super().__init__()
        self.config = dict(config)
        self.kind = config["kind"]
        self.backbone = Backbone(
            config["widths"],
            config["convs"],
            config["stem_stride"],
            config["batch_norm"],
            config.get("coord_channels", False),
            config.get("head_pool", CROP),
        )
        widths = config["widths"]
        last = widths[4] * config.get("head_pool", CROP) ** 2
        head_bn = config.get("head_batch_norm", False)
        if self.kind == "direct":
            self.direct_head = _mlp([last, *config["direct_hidden"], 2 * NUM_POINTS], head_bn)
        else:
            self.coarse_head = _mlp([last, *config["coarse_hidden"], 2 * COARSE_POINTS], head_bn)
            self.refine_heads = nn.ModuleList(
                _mlp([widths[4 - i] * CROP * CROP, *config["refine_hidden"], 6])
                for i in range(1, REFINE_STEPS + 1)
            )
            for head in self.refine_heads:  # start as the midpoint subdivision of the segment
                nn.init.zeros_(head[-1].weight)
                nn.init.zeros_(head[-1].bias)
        self.aux_head = nn.Conv2d(widths[2], 2, 1) if config.get("aux_head") else None
        if config.get("freeze_backbone"):
            for p in self.backbone.parameters():
                p.requires_grad_(False)

    def train(self, mode: bool = True) -> PerceptionNet:
        super().train(mode)
        if self.config.get("freeze_backbone"):
            self.backbone.eval()  # frozen: batch-norm statistics stay as loaded
        return self

    def levels(self, image: torch.Tensor, coarse: torch.Tensor | None = None) -> list[torch.Tensor]:
        """Every level's points; ``coarse`` (B, 9, 2) replaces the coarse head (tracking mode)."""
        return self.levels_from_features(*self.backbone(image), coarse)

    def levels_from_features(
        self,
        features: list[torch.Tensor],
        pooled: torch.Tensor,
        coarse: torch.Tensor | None = None,
    ) -> list[torch.Tensor]:
        """:meth:`levels` on the backbone's outputs, so that one backbone pass can feed the coarse
        head and, in training, refinements from other coarse chains too."""
        flat = pooled.flatten(1)
        if self.kind == "direct":
            return [self.direct_head(flat).reshape(-1, NUM_POINTS, 2)]
        if coarse is None:
            coarse = self.coarse_head(flat).reshape(-1, COARSE_POINTS, 2)
        levels = [coarse]
        points = coarse
        scale, min_side = self.config["region_scale"], self.config["region_min_side"]
        for i, head in enumerate(self.refine_heads, start=1):
            centre, half, axis = region_frames(points, scale, min_side)
            crops = crop_regions(features[4 - i], centre, half, axis)
            delta = head(crops.flatten(2)).reshape(*centre.shape[:2], 3, 2)
            reach = (0.5 * (points[:, 1:] - points[:, :-1]).norm(dim=-1) / half)[..., None]
            prior = torch.cat([-reach, torch.zeros_like(reach), reach], -1)  # x of start/mid/end
            prior = torch.stack([prior, torch.zeros_like(prior)], -1)
            local = prior + delta
            image_points = region_to_image(local, centre, half, axis)
            points = merge_segments(
                image_points[:, :, 0], image_points[:, :, 1], image_points[:, :, 2]
            )
            levels.append(points)
        return levels

    def forward(
        self, image: torch.Tensor, coarse: torch.Tensor | None = None, passes: int = 1
    ) -> torch.Tensor:
        """The 65 points; with ``passes`` > 1 the refinement steps run again from the previous
        pass's chain subsampled to 9 points (the tracking mode on the network's own estimate),
        on the same backbone features."""
        if passes < 1:
            raise ValueError(f"passes is {passes}, expected at least 1")
        features, pooled = self.backbone(image)
        points = self.levels_from_features(features, pooled, coarse)[-1]
        if self.kind == "coarse_to_fine":
            for _ in range(passes - 1):
                start = subsample(points, COARSE_POINTS)
                points = self.levels_from_features(features, pooled, start)[-1]
        return points


def load_backbone_weights(model: PerceptionNet, path: str) -> list[str]:
    """Loads convolution weights into the backbone: either a state dict of this backbone
    (``backbone.*`` or bare keys), or a VGG16 ``features.N.weight/bias`` dict matched to the
    convolutions in order (the paper preset). Returns the loaded keys."""
    state = torch.load(path, map_location="cpu", weights_only=True)
    if isinstance(state, dict) and "state_dict" in state:
        state = state["state_dict"]
    if not isinstance(state, dict):
        raise ValueError(f"backbone weights {path}: expected a state dict, got {type(state)}")
    own = model.backbone.state_dict()
    mapped: dict[str, torch.Tensor] = {}
    vgg = sorted(
        {int(k.split(".")[1]) for k in state if k.startswith("features.") and k.endswith(".weight")}
    )
    if vgg:
        convs = [n for n, m in model.backbone.named_modules() if isinstance(m, nn.Conv2d)]
        if len(vgg) != len(convs):
            raise ValueError(
                f"backbone weights {path}: {len(vgg)} convolutions, this backbone has {len(convs)}"
            )
        for index, name in zip(vgg, convs, strict=False):
            mapped[f"{name}.weight"] = state[f"features.{index}.weight"]
            if f"{name}.bias" in own and f"features.{index}.bias" in state:
                mapped[f"{name}.bias"] = state[f"features.{index}.bias"]
    else:
        for key, value in state.items():
            key = key[len("backbone.") :] if key.startswith("backbone.") else key
            if key in own:
                mapped[key] = value
    if not mapped:
        raise ValueError(f"backbone weights {path}: no key fits this backbone")
    for key, value in mapped.items():
        if own[key].shape != value.shape:
            raise ValueError(
                f"backbone weights {path}: {key} has shape {tuple(value.shape)}, "
                f"expected {tuple(own[key].shape)}"
            )
    model.backbone.load_state_dict(mapped, strict=False)
    return sorted(mapped)
