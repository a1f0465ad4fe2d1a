"""Synthetic ropes for the image loss's tests, test vectors and benchmark: a wave of 65 evenly
spaced points, and its picture as a soft stroke."""

from __future__ import annotations

import numpy as np


def wave_points(
    width: float, height: float, phase: float = 0.0, amplitude: float = 0.12, count: int = 65
) -> np.ndarray:
    """``count`` points (count, 2) in pixels (u, v), evenly spaced along the arc of a sine wave
    from 15 % to 85 % of the width, about the middle row, ``amplitude`` times the height high."""
    s = np.linspace(0, 1, 2000)
    dense = np.stack(
        [width * (0.15 + 0.7 * s), height * (0.5 + amplitude * np.sin(2 * np.pi * s + phase))], 1
    )
    arc = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(dense, axis=0), axis=1))])
    target = np.linspace(0, arc[-1], count)
    return np.stack([np.interp(target, arc, dense[:, 0]), np.interp(target, arc, dense[:, 1])], 1)


def stroke_image(
    points: np.ndarray,
    size: int,
    rope=(0.86, 0.12, 0.12),
    background=(0.98, 0.98, 0.98),
    width_px: float = 2.0,
) -> np.ndarray:
    """A square image (size, size, 3) in [0, 1]: pixels within ``width_px`` of the polyline take
    the rope colour, with half a pixel of antialiasing, the rest the background."""
    v, u = np.mgrid[0:size, 0:size]
    pix = np.stack([u, v], -1).reshape(-1, 1, 2).astype(float)
    a, b = points[None, :-1], points[None, 1:]
    e = b - a
    t = np.clip(((pix - a) * e).sum(-1) / (e * e).sum(-1), 0, 1)
    d = np.linalg.norm(pix - (a + t[..., None] * e), axis=-1).min(1).reshape(size, size)
    alpha = np.clip(width_px - d + 0.5, 0, 1)[..., None]
    return alpha * np.array(rope) + (1 - alpha) * np.array(background)


__all__ = ["stroke_image", "wave_points"]
