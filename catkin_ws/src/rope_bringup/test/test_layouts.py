"""rope_bringup.layouts: the strand gap and the clear layouts of the manipulation experiment."""

import math

import numpy as np
import pytest

from rope_bringup import layouts

pytestmark = pytest.mark.unit  # no catkin build needed (conftest.py)


def _line(n=65, length=1.0):
    return np.stack([np.linspace(0.0, length, n), np.zeros(n)], axis=1)


def test_strand_gap_of_a_straight_rope_is_the_arc_and_of_a_hairpin_the_strand_spacing():
    assert layouts.strand_gap_m(_line(), 0.1) == pytest.approx(0.1, abs=0.016)
    # Out 0.5 m and back 2 cm beside itself: the strands are 2 cm apart.
    out = _line(33, 0.5)
    back = out[::-1] + [0.0, 0.02]
    assert layouts.strand_gap_m(np.concatenate([out, back[1:]]), 0.1) == pytest.approx(
        0.02, abs=1e-3
    )
    # A crossing: two points (nearly) coincide.
    t = np.linspace(0.0, 2.0 * math.pi, 65)
    figure_eight = np.stack([0.2 * np.sin(t), 0.1 * np.sin(2.0 * t)], axis=1)
    assert layouts.strand_gap_m(figure_eight, 0.1) < 0.01
    assert layouts.strand_gap_m(_line(3, 0.05), 0.1) == math.inf
    with pytest.raises(ValueError, match=r"shape \(65,\)"):
        layouts.strand_gap_m(np.zeros(65))


def test_clear_rope_has_the_length_is_smooth_and_repeats_per_seed():
    points, shape = layouts.clear_rope(np.random.default_rng(3), 1.0)
    assert points.shape == (65, 2)
    segments = np.linalg.norm(np.diff(points, axis=0), axis=1)
    np.testing.assert_allclose(segments, 1.0 / 64, rtol=1e-9)
    turns = np.abs(np.diff(np.unwrap(np.arctan2(*np.diff(points, axis=0).T[::-1]))))
    assert turns.max() < 0.5  # radians between neighbouring segments: no kinks
    x0, x1, y0, y1 = (-0.12, 0.02, -0.12, 0.12)
    assert x0 <= points[:, 0].mean() <= x1 and y0 <= points[:, 1].mean() <= y1
    again, _ = layouts.clear_rope(np.random.default_rng(3), 1.0)
    np.testing.assert_array_equal(points, again)
    other, _ = layouts.clear_rope(np.random.default_rng(4), 1.0)
    assert np.abs(other - points).max() > 0.01
    with pytest.raises(ValueError, match="length_m is -1"):
        layouts.clear_rope(np.random.default_rng(0), -1.0)


def test_clear_rope_near_scales_with_the_radius():
    rng = np.random.default_rng(7)
    start, shape = layouts.clear_rope(rng, 1.0)
    same = layouts.clear_rope_near(np.random.default_rng(1), shape, 0.0)
    np.testing.assert_allclose(same, start, atol=1e-12)
    near = [
        np.linalg.norm(
            layouts.clear_rope_near(np.random.default_rng(s), shape, 0.1) - start, axis=1
        ).mean()
        for s in range(20)
    ]
    far = [
        np.linalg.norm(
            layouts.clear_rope_near(np.random.default_rng(s), shape, 0.4) - start, axis=1
        ).mean()
        for s in range(20)
    ]
    assert 0.0 < np.mean(near) < np.mean(far)
    with pytest.raises(ValueError, match="radius_m is 2"):
        layouts.clear_rope_near(rng, shape, 2.0)
