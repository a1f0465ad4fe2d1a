"""The torch image loss against the C++ one, on the shared vectors in tests/data/image_loss_vectors:
the real C++ binary (rosrun rope_estimator_cpp image_loss_cases) evaluates every case, torch
recomputes it, and both must agree to a relative 1e-4 (the C++ gtest checks the other way round)."""

import json
import pathlib
import subprocess

import cv2
import numpy as np
import pytest
import torch

from rope_learning.image_loss.loss import ImageLossOptions, image_loss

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


@pytest.mark.parametrize("model_refresh", [8, 3])
def test_the_refiners_agree_step_by_step(tmp_path, model_refresh):
    """C++ refine_image and rope_learning.image_loss.refiner: the same total loss (image loss plus
    chain regulariser) at every one of the rigid stage's 12 and the point stage's 5 fixed
    iterations, on a shared case started 3 px off; the colour model refitted (and the best state
    scored again) every 8 evaluations (the default: once in the rigid stage) or every 3 (both
    stages)."""
    from rope_learning.image_loss.refiner import RefinerOptions, refine, refiner_loss_options

    case = json.loads(VECTORS.read_text())["cases"][1]  # GMM, no clipping
    # refine_image resamples its init to 65 points at equal steps along the polyline; the torch
    # refiner starts from the same resampling.
    raw = np.array(case["points_px"]) + np.array([2.0, -2.2])  # a rigid stage with work to do
    arc = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(raw, axis=0), axis=1))])
    even = np.linspace(0, arc[-1], 65)
    start = np.stack([np.interp(even, arc, raw[:, 0]), np.interp(even, arc, raw[:, 1])], 1)
    (tmp_path / "init.json").write_text(json.dumps({"points_px": raw.tolist()}))
    subprocess.run(
        [
            "rosrun",
            "rope_estimator_cpp",
            "refine_image",
            "--image",
            str(VECTORS.parent / case["image"]),
            "--init",
            str(tmp_path / "init.json"),
            "--out",
            str(tmp_path / "out.json"),
            "--iterations",
            "5",
            "--fixed-iterations",
            "--scale",  # the twin's algorithm: the image's pixels, straight segments, no pyramid
            "off",
            "--sigma",
            str(case["sigma_px"]),
            "--no-clip",
            "--model-refresh",
            str(model_refresh),
        ],
        check=True,
        timeout=60,
        stdout=subprocess.DEVNULL,
    )
    cpp_losses = json.loads((tmp_path / "out.json").read_text())["loss"]
    image = cv2.imread(str(VECTORS.parent / case["image"]))[..., ::-1].copy()
    options = RefinerOptions(
        loss=refiner_loss_options(sigma_px=case["sigma_px"], clip_occlusion=False),
        max_iterations=5,
        fixed_iterations=True,
        model_refresh=model_refresh,
    )
    _, torch_losses = refine(
        torch.from_numpy(image).to(torch.float64) / 255.0,
        torch.from_numpy(start),
        options,
    )
    assert len(cpp_losses) == len(torch_losses) == 12 + 5
    np.testing.assert_allclose(torch_losses, cpp_losses, rtol=1e-4)
    assert min(torch_losses[:12]) < torch_losses[0]  # the rigid stage found a better place
