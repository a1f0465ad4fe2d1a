"""The ideal top-down camera every node shares; the twin of rope_common/topdown_camera.h.

A square image of ``size_px`` pixels covers a square workspace of side ``workspace_m`` centred on
the ``table`` origin, the robot at the bottom of the image: table +x points up, table +y left.

- table (x, y): metres;
- pixels (u, v): u right, v down, the centre of pixel (i, j) at (i, j) (OpenCV);
- normalised (nx, ny) in [-1, 1]: the outer image edges, as ``affine_grid``/``grid_sample`` with
  ``align_corners=False``; nx = -y / (workspace_m / 2), ny = -x / (workspace_m / 2).

Every function takes arrays of shape (..., 2) (numpy or torch) and returns the same shape.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


def _swap_xy(a):
    """(a, b) -> (b, a) along the last axis, for numpy arrays and torch tensors alike."""
    return a.flip(-1) if hasattr(a, "flip") else a[..., ::-1]


@dataclass(frozen=True)
class TopDownCamera:
    workspace_m: float
    size_px: int = 224

    def __post_init__(self) -> None:
        if not (self.workspace_m > 0.0 and math.isfinite(self.workspace_m)):
            raise ValueError(f"workspace_m is {self.workspace_m}, expected a positive length")
        if self.size_px <= 0:
            raise ValueError(f"size_px is {self.size_px}, expected > 0")

    @property
    def metres_per_pixel(self) -> float:
        return self.workspace_m / self.size_px

    def table_to_normalized(self, xy_m):
        half = self.workspace_m / 2.0
        return -_swap_xy(xy_m) / half

    def normalized_to_table(self, n):
        half = self.workspace_m / 2.0
        return -_swap_xy(n) * half

    def normalized_to_pixel(self, n):
        return ((n + 1.0) * self.size_px - 1.0) / 2.0

    def pixel_to_normalized(self, uv):
        return (2.0 * uv + 1.0) / self.size_px - 1.0

    def table_to_pixel(self, xy_m):
        return self.normalized_to_pixel(self.table_to_normalized(xy_m))

    def pixel_to_table(self, uv):
        return self.normalized_to_table(self.pixel_to_normalized(uv))
