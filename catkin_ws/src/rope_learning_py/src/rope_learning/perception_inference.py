"""Using a trained perception network on images from anywhere: fitting an image of any size to the
network's 224 x 224 input and mapping the points back, and drawing overlays.

Fitting: the image is padded to a square (the shorter side on both ends, replicating the edge
pixels, so nothing of the rope is cut off and the padding looks like the table beside it), then
resized to 224 x 224 with area averaging. A point (u, v) of the 224 image maps back to
((u + 0.5) s / 224 - 0.5 - left, (v + 0.5) s / 224 - 0.5 - top) in the input, with s the square's
side and (left, top) the padding.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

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


def draw_overlay(
    rgb: np.ndarray,
    predicted_px: np.ndarray,
    truth_px: np.ndarray | None = None,
    scale: int = 2,
    label: str = "",
) -> np.ndarray:
    """The image enlarged ``scale`` times with the prediction (green, dots on its points) and the
    truth (blue) drawn over it; returns RGB."""
    big = cv2.resize(rgb, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST)

    def chain(points, colour, dots):
        pts = np.round((np.asarray(points) + 0.5) * scale - 0.5).astype(np.int32)
        cv2.polylines(big, [pts.reshape(-1, 1, 2)], False, colour, 1, cv2.LINE_AA)
        if dots:
            for p in pts:
                cv2.circle(big, tuple(int(c) for c in p), 2, colour, -1, cv2.LINE_AA)
            cv2.circle(big, tuple(int(c) for c in pts[0]), 4, colour, 1, cv2.LINE_AA)

    if truth_px is not None:
        chain(truth_px, (0, 80, 255), False)
    chain(predicted_px, (0, 170, 0), True)
    if label:
        cv2.putText(big, label, (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    return big


def save_rgb(path, rgb: np.ndarray) -> None:
    if not cv2.imwrite(str(path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)):
        raise OSError(f"could not write {path}")
