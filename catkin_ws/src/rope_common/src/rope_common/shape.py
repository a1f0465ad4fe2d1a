"""How smooth a rope is: the turning angles between neighbouring segments of its state."""

import numpy as np


def turning_angles(points: np.ndarray) -> np.ndarray:
    """Angle between each pair of neighbouring segments, radians (0 for a straight rope).

    @param points: [..., N, D] points (N >= 3). @return [..., N - 2] angles."""
    points = np.asarray(points, dtype=np.float64)
    if points.ndim < 2 or points.shape[-2] < 3:
        raise ValueError(f"points have shape {points.shape}, expected [..., N >= 3, D]")
    segments = np.diff(points, axis=-2)
    lengths = np.linalg.norm(segments, axis=-1, keepdims=True)
    unit = segments / np.maximum(lengths, 1e-12)
    cosines = np.clip((unit[..., 1:, :] * unit[..., :-1, :]).sum(-1), -1.0, 1.0)
    return np.arccos(cosines)


def kink_share(points: np.ndarray, threshold_rad: float = np.pi / 4) -> np.ndarray:
    """Share of the turning angles above `threshold_rad` (45 degrees by default), per rope.

    A 12 mm rope bends to a radius of 2 cm at most at a 45 degree turn between segments of a
    1 m rope's 65-point state: a rope with many such turns is crumpled.
    @param points: [..., N, D]. @return [...] shares in [0, 1]."""
    return (turning_angles(points) > threshold_rad).mean(-1)
