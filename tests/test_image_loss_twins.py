"""The torch image loss against the C++ one, on the shared vectors in tests/data/image_loss_vectors:
the real C++ binary (rosrun rope_estimator_cpp image_loss_cases) evaluates every case, torch
recomputes it, and both must agree to a relative 1e-4 (the C++ gtest checks the other way round)."""

import json
import pathlib
import subprocess

import cv2
import numpy as np
import torch

from rope_learning.image_loss import ImageLossOptions, image_loss

VECTORS = pathlib.Path(__file__).resolve().parent / "data" / "image_loss_vectors" / "cases.json"


def test_torch_and_cpp_agree_on_the_shared_vectors(tmp_path):
    out = tmp_path / "cpp.json"
    subprocess.run(
        [
            "rosrun",
            "rope_estimator_cpp",
            "image_loss_cases",
            "--cases",
            str(VECTORS),
            "--out",
            str(out),
        ],
        check=True,
        timeout=120,
    )
    cpp = json.loads(out.read_text())
    cases = json.loads(VECTORS.read_text())["cases"]
    assert len(cpp) == len(cases) >= 4
    for case, theirs in zip(cases, cpp, strict=False):
        image = cv2.imread(str(VECTORS.parent / case["image"]))[..., ::-1].copy()
        points = torch.tensor(case["points_px"], dtype=torch.float64)[None].requires_grad_(True)
        options = ImageLossOptions(
            kind=case["kind"], sigma_px=case["sigma_px"], clip_occlusion=case["clip_occlusion"]
        )
        loss = image_loss(torch.from_numpy(image)[None], points, options)
        loss.sum().backward()
        ours = points.grad[0].numpy()
        cpp_gradient = np.array(theirs["gradient"])
        assert abs(loss.item() - theirs["loss"]) <= 1e-4 * abs(theirs["loss"]), case["image"]
        assert np.linalg.norm(ours - cpp_gradient) <= 1e-4 * np.linalg.norm(cpp_gradient), case[
            "image"
        ]
        assert np.abs(ours - cpp_gradient).max() <= 1e-4 * np.abs(cpp_gradient).max(), case["image"]
