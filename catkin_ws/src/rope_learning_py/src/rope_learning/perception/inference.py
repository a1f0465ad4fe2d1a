"""Using a trained perception network on images from anywhere: fitting an image of any size to the
network's 224 x 224 input and mapping the points back; loading a trained network and predicting
(the 8 symmetries, the tracking mode). Overlays are drawn by rope_common.overlays.

Fitting: the image is padded to a square (the shorter side on both ends, replicating the edge
pixels, so nothing of the rope is cut off and the padding looks like the table beside it), then
resized to 224 x 224 with area averaging. A point (u, v) of the 224 image maps back to
((u + 0.5) s / 224 - 0.5 - left, (v + 0.5) s / 224 - 0.5 - top) in the input, with s the square's
side and (left, top) the padding.
"""

from __future__ import annotations

import pathlib
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
import torch

from rope_learning.perception.chains import orient_like
from rope_learning.perception.data import (
    dihedral,
    undo_dihedral,
)
from rope_learning.perception.dense import DenseNet
from rope_learning.perception.model import (
    PerceptionNet,
    normalize_images,
    perception_config,
)
from rope_learning.training.checkpoints import (
    CheckpointError,
    load_weights,
    read_checkpoint,
)

CHECKPOINT_KIND = "perception"


def full_config(config: dict[str, Any]) -> dict[str, Any]:
    """A config with the keys it predates at their defaults; unknown keys are refused."""
    rest = {k: v for k, v in config.items() if k not in ("kind", "preset")}
    return perception_config(config["kind"], config["preset"], **rest)


def build_perception_model(config: dict[str, Any]) -> PerceptionNet | DenseNet:
    """The network of a full config (as perception_config makes); unknown keys are refused."""
    config = full_config(config)
    return DenseNet(config) if config["kind"] == "dense" else PerceptionNet(config)


def load_perception_model(
    path: str | pathlib.Path, device: str | torch.device = "cpu"
) -> tuple[PerceptionNet, dict[str, Any]]:
    """The model of a checkpoint in eval mode on ``device``, and the checkpoint dict."""
    payload = read_checkpoint(path, CHECKPOINT_KIND)
    try:
        model = build_perception_model(payload["config"])
    except (KeyError, ValueError, TypeError) as error:
        raise CheckpointError(
            f"checkpoint {path}: config {payload['config']} is unusable: {error}"
        ) from error
    load_weights(path, model, payload["state_dict"])
    if isinstance(model, DenseNet):
        # oneDNN's convolutions in this layout: 1.35 times faster at batch 1 on one core.
        model = model.to(memory_format=torch.channels_last)
    return model.to(device).eval(), payload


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


SIZE = 224


@dataclass(frozen=True)
class Fit:
    side_px: int
    left_px: int
    top_px: int

    def to_input(self, uv224: np.ndarray) -> np.ndarray:
        scale = self.side_px / SIZE
        out = (np.asarray(uv224, np.float64) + 0.5) * scale - 0.5
        return out - np.array([self.left_px, self.top_px], np.float64)

    def to_network(self, uv: np.ndarray) -> np.ndarray:
        scale = SIZE / self.side_px
        shifted = np.asarray(uv, np.float64) + np.array([self.left_px, self.top_px], np.float64)
        return (shifted + 0.5) * scale - 0.5


def fit_image(rgb: np.ndarray) -> tuple[np.ndarray, Fit]:
    """An RGB image (H, W, 3) uint8 of any size -> the 224 x 224 network input and the fit."""
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.shape[0] < 2 or rgb.shape[1] < 2:
        raise ValueError(f"image has shape {rgb.shape}, expected (H, W, 3) with H, W >= 2")
    height, width = rgb.shape[:2]
    side = max(height, width)
    top, left = (side - height) // 2, (side - width) // 2
    square = cv2.copyMakeBorder(
        rgb, top, side - height - top, left, side - width - left, cv2.BORDER_REPLICATE
    )
    interpolation = cv2.INTER_AREA if side > SIZE else cv2.INTER_LINEAR
    fitted = cv2.resize(square, (SIZE, SIZE), interpolation=interpolation)
    return np.ascontiguousarray(fitted), Fit(side, left, top)
