"""Refining network estimates with rope_estimator_cpp's ``refine_image`` (the C++ refiner, the
self-supervised image loss) from Python tools: on an image file, or on the network's own 224 x 224
input (where the refiner's defaults, sigma 2 px, fit a rope of the simulator's width)."""

from __future__ import annotations

import json
import pathlib
import subprocess
import tempfile

import cv2
import numpy as np


def refine_file(
    image_path: str | pathlib.Path,
    points_px: np.ndarray,
    iterations: int | None = None,
    sigma: float | None = None,
) -> dict:
    """refine_image's OUT.json for ``points_px`` (K >= 2, the image's pixels) on an image file.
    RuntimeError with refine_image's message when it fails."""
    with tempfile.TemporaryDirectory() as tmp:
        init, out = pathlib.Path(tmp, "init.json"), pathlib.Path(tmp, "out.json")
        init.write_text(json.dumps({"points_px": np.asarray(points_px).tolist()}))
        command = ["rosrun", "rope_estimator_cpp", "refine_image", "--image", str(image_path)]
        command += ["--init", str(init), "--out", str(out)]
        if iterations is not None:
            command += ["--iterations", str(iterations)]
        if sigma is not None:
            command += ["--sigma", str(sigma)]
        run = subprocess.run(command, capture_output=True, text=True)
        if run.returncode != 0:
            raise RuntimeError(f"refine_image failed ({run.returncode}): {run.stderr.strip()}")
        return json.loads(out.read_text())


def refine_rgb(
    rgb: np.ndarray,
    points_px: np.ndarray,
    iterations: int | None = None,
    sigma: float | None = None,
) -> dict:
    """The same for an RGB array (H, W, 3) uint8, written losslessly to a temporary PNG."""
    with tempfile.TemporaryDirectory() as tmp:
        path = pathlib.Path(tmp, "image.png")
        if not cv2.imwrite(str(path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)):
            raise OSError(f"could not write {path}")
        return refine_file(path, points_px, iterations, sigma)
