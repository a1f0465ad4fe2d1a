"""Tests of rope_learning.image_loss: the windowed form equals the dense form, finite differences,
the occlusion clipping, bad input. (The comparison with the C++ loss is in
tests/test_image_loss_twins.py.)"""

import math

import numpy as np
import pytest
import torch

from rope_learning.image_loss.loss import (
    ImageLossOptions,
    image_loss,
    image_loss_dense,
    last_models,
)
from rope_learning.image_loss.synthetic_rope import stroke_image, wave_points


@pytest.fixture
def case():
    rng = np.random.default_rng(0)
    truth = wave_points(64, 64)
    image = stroke_image(truth, 64) + rng.uniform(0, 0.05, (64, 64, 3))
    points = truth + rng.uniform(-1.5, 1.5, truth.shape)
    return torch.from_numpy(image)[None], torch.from_numpy(points)[None]


@pytest.mark.parametrize("kind", ["gmm", "l2"])
@pytest.mark.parametrize("clip", [False, True])
def test_windowed_equals_dense_in_value_and_gradient(case, kind, clip):
    images, points = case
    options = ImageLossOptions(kind=kind, sigma_px=2.5, clip_occlusion=clip)
    p1 = points.clone().requires_grad_(True)
    p2 = points.clone().requires_grad_(True)
    l1 = image_loss(images, p1, options)
    l2 = image_loss_dense(images, p2, options)
    l1.sum().backward()
    l2.sum().backward()
    assert l1.item() == pytest.approx(l2.item(), rel=1e-10)
    np.testing.assert_allclose(p1.grad.numpy(), p2.grad.numpy(), rtol=1e-8, atol=1e-10)


@pytest.mark.parametrize("kind", ["gmm", "l2"])
def test_gradient_matches_finite_differences_with_the_colour_model_held(case, kind):
    images, points = case
    options = ImageLossOptions(kind=kind, sigma_px=2.5, clip_occlusion=False)
    p = points.clone().requires_grad_(True)
    image_loss(images, p, options).sum().backward()
    models = last_models()
    h = 1e-5
    for i in (0, 7, 32, 64):
        for c in (0, 1):
            plus, minus = points.clone(), points.clone()
            plus[0, i, c] += h
            minus[0, i, c] -= h
            numeric = (
                image_loss(images, plus, options, models)
                - image_loss(images, minus, options, models)
            ).item() / (2 * h)
            assert p.grad[0, i, c].item() == pytest.approx(numeric, rel=1e-4, abs=1e-6)


def test_batch_of_images_is_the_images_one_by_one(case):
    images, points = case
    flipped = torch.flip(images, dims=[2])
    other = points.clone()
    other[..., 0] = 63 - other[..., 0]
    batch = image_loss(torch.cat([images, flipped]), torch.cat([points, other]))
    assert batch[0].item() == pytest.approx(image_loss(images, points).item(), rel=1e-12)
    assert batch[1].item() == pytest.approx(image_loss(flipped, other).item(), rel=1e-12)


def test_grouped_evaluation_equals_one_batch_in_value_gradient_and_colour_models(case):
    """A zigzag chain with long segments beside ordinary ones: evaluated in groups (each image
    alone under a budget of 1) the losses, gradients and fitted colour models are those of the
    whole batch at once."""
    images, points = case
    zigzag = points.clone()
    zigzag[0, 1::2, 1] = 60.0
    zigzag[0, ::2, 1] = 3.0
    batch_images = torch.cat([images, torch.flip(images, dims=[2]), images])
    batch_points = torch.cat([points, points.flip(1), zigzag])
    results = []
    for budget in (10**12, 1):
        p = batch_points.clone().requires_grad_(True)
        loss = image_loss(batch_images, p, ImageLossOptions(clip_occlusion=False), None, budget)
        (loss * torch.tensor([1.0, 2.0, 3.0], dtype=loss.dtype)).sum().backward()
        results.append((loss.detach(), p.grad, last_models()))
    (whole, grad_whole, models_whole), (grouped, grad_grouped, models_grouped) = results
    np.testing.assert_allclose(grouped.numpy(), whole.numpy(), rtol=1e-12)
    np.testing.assert_allclose(grad_grouped.numpy(), grad_whole.numpy(), rtol=1e-9, atol=1e-12)
    for k in range(2):
        for j in range(3):
            np.testing.assert_allclose(models_grouped[k][j].numpy(), models_whole[k][j].numpy())
    held = image_loss(batch_images, batch_points, None, models_whole, 1)
    np.testing.assert_allclose(
        held.numpy(), image_loss(batch_images, batch_points, None, models_whole).numpy()
    )


def test_occluded_pixels_exert_no_force_when_clipped():
    truth = wave_points(96, 96)
    image = stroke_image(truth, 96)
    u0, u1 = int(truth[20, 0]), int(truth[40, 0])
    image[:, u0 : u1 + 1] = 0.98  # a white occluder over points 20..40
    images, points = torch.from_numpy(image)[None], torch.from_numpy(truth)[None]
    forces = []
    for clip in (True, False):
        p = points.clone().requires_grad_(True)
        image_loss(images, p, ImageLossOptions(clip_occlusion=clip)).sum().backward()
        forces.append(p.grad[0, 24:37].norm().item())
    assert forces[0] < 1e-9
    assert forces[1] > 1.0


def test_bad_input_is_rejected():
    with pytest.raises(ValueError, match="expected \\(B, H, W, 3\\)"):
        image_loss(torch.zeros(1, 8, 8), torch.zeros(1, 65, 2))
    with pytest.raises(ValueError, match="NaN or Inf"):
        image_loss(torch.zeros(1, 8, 8, 3), torch.full((1, 65, 2), math.nan))
    with pytest.raises(ValueError, match="kind is 'l1'"):
        ImageLossOptions(kind="l1")


def test_chain_regularizer_holds_a_known_rope_length():
    from rope_learning.image_loss.refiner import RefinerOptions, chain_regularizer

    x = torch.arange(10, dtype=torch.float64) * 3.0
    chain = torch.stack([x, torch.zeros_like(x)], -1)[None]  # 27 px, even and straight
    assert float(chain_regularizer(chain, RefinerOptions())) == pytest.approx(0.0, abs=1e-12)
    exact = RefinerOptions(rope_length_px=27.0)
    assert float(chain_regularizer(chain, exact)) == pytest.approx(0.0, abs=1e-12)
    short = RefinerOptions(rope_length_px=27.0 / 1.1)  # the chain is 10 % too long
    expected = short.rope_length_weight * 0.01
    assert float(chain_regularizer(chain, short)) == pytest.approx(expected, rel=1e-9)
    chain.requires_grad_(True)
    chain_regularizer(chain, short).sum().backward()
    grad = chain.grad[0]
    assert grad[0, 0] < 0 < grad[-1, 0]  # descent moves the ends inward
    assert float(grad[1:-1].abs().max()) < 1e-9


def test_bench_image_loss_measures_every_form_and_the_same_batch_losses():
    import json

    from rope_common.testing import rosrun

    result = rosrun(
        "rope_learning_py", "bench_image_loss", "--size", 48, "--batch", 3, "--repeats", 1, "--json"
    )
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout.strip().splitlines()[-1])
    assert set(summary["ms"]) == {
        f"{case}_{dtype}"
        for case, dtype in [
            ("windowed", "float32"),
            ("dense", "float32"),
            ("windowed", "float64"),
            ("dense", "float64"),
            ("grouped", "float64"),
            ("one_window", "float64"),
        ]
    }
    assert all(ms > 0 for ms in summary["ms"].values())
    assert summary["grouped_loss_max_rel_diff"] < 1e-9
    assert summary["one_window_over_grouped_time"] > 0
    bad = rosrun("rope_learning_py", "bench_image_loss", "--repeats", 0)
    assert bad.returncode == 2 and "--repeats is 0" in bad.stderr
