"""Tests of rope_common.shape: turning angles and the share of kinks."""

import numpy as np
import pytest

from rope_common.shape import kink_share, turning_angles

pytestmark = pytest.mark.unit


def test_straight_rope_turns_nowhere_and_a_right_angle_is_found():
    straight = np.stack([np.linspace(0, 1, 65), np.zeros(65)], axis=1)
    assert np.allclose(turning_angles(straight), 0.0)
    corner = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [2.0, 1.0]])
    assert np.allclose(turning_angles(corner), [np.pi / 2, np.pi / 2])


def test_kink_share_counts_angles_over_the_threshold_per_rope():
    zigzag = np.array([[i * 0.01, 0.01 * (i % 2)] for i in range(65)])  # 90 degree turns
    arc = np.stack([np.cos(np.linspace(0, np.pi, 65)), np.sin(np.linspace(0, np.pi, 65))], 1)
    shares = kink_share(np.stack([zigzag, arc]))
    assert shares.shape == (2,)
    assert shares[0] == pytest.approx(1.0)
    assert shares[1] == 0.0  # a half circle turns by pi / 64 per joint
    assert kink_share(arc, threshold_rad=np.pi / 100) == pytest.approx(1.0)


def test_too_few_points_is_an_error_naming_the_shape():
    with pytest.raises(ValueError, match=r"\(2, 2\)"):
        turning_angles(np.zeros((2, 2)))
