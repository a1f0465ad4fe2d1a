"""Drawing estimated ropes over images, once for every tool that writes overlays (evaluation,
estimation, the demo's contact sheet). Points are in the image's pixels (x right, y down, pixel
centres at integers); a canvas enlarged ``scale`` times maps them to ((p + 0.5) scale - 0.5)."""

from __future__ import annotations

import cv2
import numpy as np


def enlarged(image: np.ndarray, scale: int = 1, size: tuple[int, int] | None = None) -> np.ndarray:
    """A copy of ``image`` enlarged ``scale`` times (or to ``size``, width and height) with the
    nearest pixel, so that the drawing stays sharp."""
    if size is not None:
        return cv2.resize(image, size, interpolation=cv2.INTER_NEAREST)
    return cv2.resize(image, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST)


def canvas_points(points_px: np.ndarray, scale: int = 1) -> np.ndarray:
    """Integer canvas coordinates of ``points_px`` on a canvas enlarged ``scale`` times."""
    points = np.asarray(points_px)
    return np.round(points if scale == 1 else (points + 0.5) * scale - 0.5).astype(np.int32)


def draw_chain(
    canvas: np.ndarray,
    points_px: np.ndarray,
    colour: tuple[int, int, int],
    scale: int = 1,
    thickness: int = 1,
    dots_every: int = 0,
    ring_start: bool = False,
) -> np.ndarray:
    """Draws a chain in place as an anti-aliased polyline; ``dots_every`` k > 0 adds a dot on every
    k-th point, ``ring_start`` a ring on the first (node 0). Returns the canvas."""
    pts = canvas_points(points_px, scale)
    cv2.polylines(canvas, [pts.reshape(-1, 1, 2)], False, colour, thickness, cv2.LINE_AA)
    if dots_every > 0:
        for p in pts[::dots_every]:
            cv2.circle(canvas, tuple(int(c) for c in p), 2, colour, -1, cv2.LINE_AA)
    if ring_start:
        cv2.circle(canvas, tuple(int(c) for c in pts[0]), 4, colour, 1, cv2.LINE_AA)
    return canvas


def shaded(image: np.ndarray, mask: np.ndarray, tint: tuple[int, int, int]) -> np.ndarray:
    """A copy of ``image`` with the pixels where ``mask`` > 0 halved and tinted (a ground-truth
    mask under the drawn chains)."""
    out = image.copy()
    out[mask > 0] = (0.5 * out[mask > 0] + tint).astype(np.uint8)
    return out


def put_label(
    canvas: np.ndarray,
    text: str,
    origin: tuple[int, int] = (6, 18),
    font_scale: float = 0.5,
    thickness: int = 1,
) -> np.ndarray:
    """Black text at ``origin`` (its baseline's left end), in place."""
    cv2.putText(
        canvas,
        text,
        origin,
        cv2.FONT_HERSHEY_SIMPLEX,
        font_scale,
        (0, 0, 0),
        thickness,
        cv2.LINE_AA,
    )
    return canvas


def prediction_overlay(
    rgb: np.ndarray,
    predicted_px: np.ndarray,
    truth_px: np.ndarray | None = None,
    scale: int = 2,
    label: str = "",
) -> np.ndarray:
    """The image enlarged ``scale`` times with the prediction (green, a dot on each point, a ring
    on node 0) and the truth (blue) drawn over it; RGB."""
    big = enlarged(rgb, scale)
    if truth_px is not None:
        draw_chain(big, truth_px, (0, 80, 255), scale)
    draw_chain(big, predicted_px, (0, 170, 0), scale, dots_every=1, ring_start=True)
    if label:
        put_label(big, label)
    return big


def save_rgb(path, rgb: np.ndarray) -> None:
    """Writes an RGB image (PNG, JPEG by the suffix); OSError naming the path when it cannot."""
    if not cv2.imwrite(str(path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)):
        raise OSError(f"could not write {path}")
