"""rope_common.overlays: where a chain lands on a plain and an enlarged canvas, the mask shading,
the prediction overlay's colours, and a write that fails."""

import numpy as np
import pytest

from rope_common import overlays

pytestmark = pytest.mark.unit  # no catkin build needed (conftest.py)


def test_canvas_points_map_pixel_centres_onto_the_enlarged_canvas():
    points = np.array([[0.0, 0.0], [10.0, 3.0]])
    assert overlays.canvas_points(points).tolist() == [[0, 0], [10, 3]]
    # pixel (i, j) covers canvas pixels 2i..2i+1: its centre lands at 2i + 0.5, rounded
    assert overlays.canvas_points(points, 2).tolist() == [[0, 0], [20, 6]]
    assert overlays.canvas_points(points, 3).tolist() == [[1, 1], [31, 10]]


def test_a_chain_is_drawn_through_its_points_and_nowhere_far_from_them():
    canvas = np.zeros((40, 60, 3), np.uint8)
    chain = np.array([[5.0, 20.0], [55.0, 20.0]])
    overlays.draw_chain(canvas, chain, (0, 255, 0), thickness=1)
    assert canvas[20, 5:56, 1].min() > 0  # along the line
    assert canvas[:15, :, :].max() == 0 and canvas[26:, :, :].max() == 0  # nothing far off
    assert canvas[..., 0].max() == 0 and canvas[..., 2].max() == 0  # only the colour asked


def test_shaded_halves_and_tints_only_the_masked_pixels():
    image = np.full((4, 4, 3), 200, np.uint8)
    mask = np.zeros((4, 4), np.uint8)
    mask[1, 2] = 255
    out = overlays.shaded(image, mask, (0, 0, 120))
    assert out[1, 2].tolist() == [100, 100, 220]
    assert (np.delete(out.reshape(-1, 3), 1 * 4 + 2, axis=0) == 200).all()
    assert (image == 200).all()  # the input stays


def test_the_prediction_is_green_over_the_blue_truth_on_a_doubled_image():
    rgb = np.full((32, 32, 3), 255, np.uint8)
    truth = np.stack([np.linspace(2, 29, 65), np.full(65, 8.0)], 1)
    predicted = truth + [0.0, 14.0]
    big = overlays.prediction_overlay(rgb, predicted, truth, scale=2)
    assert big.shape == (64, 64, 3)
    truth_row, predicted_row = big[17, 10:50], big[45, 10:50]
    assert (truth_row[:, 2] > truth_row[:, 1]).all()  # blue-ish where the truth is
    assert (predicted_row[:, 1] > predicted_row[:, 0]).all()  # green where the prediction is


def test_save_rgb_names_the_path_it_cannot_write(tmp_path):
    with pytest.raises(OSError, match="could not write"):
        overlays.save_rgb(tmp_path / "no" / "such" / "folder.png", np.zeros((4, 4, 3), np.uint8))
    overlays.save_rgb(tmp_path / "ok.png", np.zeros((4, 4, 3), np.uint8))
    assert (tmp_path / "ok.png").stat().st_size > 0
