"""Tests of rope_common.topdown_camera at the points the C++ twin is tested at, numpy and torch."""

import numpy as np
import pytest
import torch

from rope_common.topdown_camera import TopDownCamera

pytestmark = pytest.mark.unit  # no catkin build needed (conftest.py)


def test_known_points():
    camera = TopDownCamera(1.12, 224)
    assert camera.metres_per_pixel == pytest.approx(0.005)
    np.testing.assert_allclose(camera.table_to_pixel(np.array([0.0, 0.0])), [111.5, 111.5])
    np.testing.assert_allclose(camera.table_to_pixel(np.array([0.56, 0.56])), [-0.5, -0.5])
    np.testing.assert_allclose(camera.table_to_pixel(np.array([-0.56, -0.56])), [223.5, 223.5])
    np.testing.assert_allclose(
        camera.pixel_to_table(np.array([112.5, 111.5])), [0.0, -0.005], atol=1e-12
    )
    np.testing.assert_allclose(camera.table_to_normalized(np.array([0.28, -0.56])), [1.0, -0.5])
    np.testing.assert_allclose(camera.normalized_to_pixel(np.array([-1.0, 1.0])), [-0.5, 223.5])
    np.testing.assert_allclose(
        camera.pixel_to_normalized(np.array([111.5, 0.0])), [0.0, -223.0 / 224.0]
    )


def test_batches_invert_and_torch_agrees_with_numpy():
    camera = TopDownCamera(0.9)
    xy = np.random.default_rng(0).uniform(-0.45, 0.45, size=(4, 65, 2))
    np.testing.assert_allclose(camera.pixel_to_table(camera.table_to_pixel(xy)), xy, atol=1e-12)
    np.testing.assert_allclose(
        camera.normalized_to_table(camera.table_to_normalized(xy)), xy, atol=1e-12
    )
    n = camera.table_to_normalized(xy)
    np.testing.assert_allclose(
        camera.pixel_to_normalized(camera.normalized_to_pixel(n)), n, atol=1e-12
    )
    from_torch = camera.table_to_normalized(torch.from_numpy(xy)).numpy()
    np.testing.assert_allclose(from_torch, camera.table_to_normalized(xy), atol=1e-12)


def test_bad_parameters():
    with pytest.raises(ValueError, match="workspace_m is 0.0"):
        TopDownCamera(0.0)
    with pytest.raises(ValueError, match="size_px is 0"):
        TopDownCamera(1.0, 0)
