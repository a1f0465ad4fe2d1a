"""rope_common.mask_metrics: a mask's centre line, distances to a polyline, clicked starts."""

import cv2
import numpy as np
import pytest

from rope_common.mask_metrics import along, centre_line, clicked_start, distance_to_line


def test_distance_to_line_is_the_distance_to_the_nearest_segment():
    line = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]])
    points = np.array([[5.0, 3.0], [12.0, 5.0], [-4.0, 3.0], [10.0, 0.0]])
    assert distance_to_line(points, line) == pytest.approx([3.0, 2.0, 5.0, 0.0])


def test_centre_line_of_a_drawn_tube_lies_on_its_axis():
    s = np.linspace(0, 1, 500)
    axis = np.stack([40 + 520 * s, 240 + 120 * np.sin(1.5 * np.pi * s)], 1)
    mask = np.zeros((480, 640), np.uint8)
    cv2.polylines(mask, [np.round(axis * 16).astype(np.int32)], False, 255, 15, cv2.LINE_8, 4)
    line, width = centre_line(mask)
    assert width == pytest.approx(15.0, rel=0.15)
    steps = np.linalg.norm(np.diff(line, axis=0), axis=1)
    assert steps.max() < 1.5
    assert np.median(distance_to_line(line, axis)) < 0.7
    # It runs end to end (the skeleton stops about half a width short of the tube's ends).
    assert distance_to_line(axis[[0, -1]], line).max() < width


def test_clicked_start_is_seeded_noise_of_the_given_rms_around_equal_steps():
    line = along(np.array([[0.0, 0.0], [400.0, 0.0]]), 401)
    starts = [clicked_start(line, 5, 6.0, np.random.default_rng(k)) for k in range(400)]
    offsets = np.concatenate([s - along(line, 5) for s in starts])
    assert np.sqrt((offsets**2).sum(1).mean()) == pytest.approx(6.0, rel=0.05)
    again = clicked_start(line, 5, 6.0, np.random.default_rng(3))
    assert np.array_equal(again, starts[3])
    assert np.array_equal(clicked_start(line, 5, 0.0, np.random.default_rng(0)), along(line, 5))
