"""replay_refine (rope_estimator_cpp) on a small bag written here: images of a rope with its true
state, coarse states beside it; the replay refines them back onto the rope, and a bag without the
true state is refused with the topic named."""

import json

import cv2
import numpy as np
import pytest
import rosbag
import rospy
from sensor_msgs.msg import Image

from rope_common.conversions import numpy_to_rope_state
from rope_common.testing import rosrun
from rope_common.topdown_camera import TopDownCamera


def write_bag(path, with_truth=True, coarse_offset=0.01, predicted_at=None):
    camera = TopDownCamera(1.0, 224)
    s = np.linspace(0.0, 1.0, 65)
    truth_px = np.stack([224 * (0.15 + 0.7 * s), 224 * (0.5 + 0.12 * np.sin(2 * np.pi * s))], 1)
    truth = camera.pixel_to_table(truth_px)
    image = np.full((224, 224, 3), 250, np.uint8)
    cv2.polylines(
        image, [np.round(truth_px * 16).astype(np.int32)], False, (220, 30, 30), 4, cv2.LINE_AA, 4
    )
    coarse = truth + np.array([coarse_offset, 0.0])  # across the rope (table x is image up)
    with rosbag.Bag(str(path), "w") as bag:
        for k in range(4):
            stamp = rospy.Time(1.0 + k)
            msg = Image(height=224, width=224, encoding="rgb8", step=224 * 3, data=image.tobytes())
            msg.header.stamp = stamp
            bag.write("/camera/image_topdown", msg, stamp)
            bag.write("/rope/state_coarse", numpy_to_rope_state(coarse, stamp), stamp)
            bag.write("/rope/state", numpy_to_rope_state(coarse, stamp), stamp)
            if with_truth:
                bag.write("/rope/state_true", numpy_to_rope_state(truth, stamp), stamp)
            if predicted_at == k:  # a planner's prediction 5 mm off, stamped with this frame
                predicted = numpy_to_rope_state(truth + np.array([0.005, 0.0]), stamp)
                bag.write("/rope/state_predicted", predicted, stamp)
    return truth


def replay(*args):
    return rosrun("rope_estimator_cpp", "replay_refine", *args)


def test_replay_refines_the_coarse_states_onto_the_rope(tmp_path):
    write_bag(tmp_path / "trial.bag")
    for extra in ([], ["--keep-better", "--slide", "5"]):
        result = replay(tmp_path / "trial.bag", "--json", *extra)
        assert result.returncode == 0, result.stderr
        out = json.loads(result.stdout)
        assert out["images"] == 4
        assert out["coarse_median_m"] > 0.009
        assert out["recorded_median_m"] == out["coarse_median_m"]
        assert out["replayed_median_m"] < 0.7 * out["coarse_median_m"]  # 10 -> 5.8-6.0 mm
    assert out["keep_better"] and out["slide_px"] == 5.0
    assert 0.0 <= out["refined_kept_share"] <= 1.0


def test_replay_tracks_a_prediction_and_holds_a_known_length(tmp_path):
    # The coarse states lie 20 cm off the rope, beyond the loss's reach; a prediction near it
    # comes with the second frame. Tracking starts frames 2-4 from it (then from their own
    # refined states) and they land on the rope; without tracking none does.
    truth = write_bag(tmp_path / "trial.bag", coarse_offset=0.2, predicted_at=1)
    length = float(np.linalg.norm(np.diff(truth, axis=0), axis=1).sum())
    plain = json.loads(replay(tmp_path / "trial.bag", "--json").stdout)
    result = replay(
        tmp_path / "trial.bag",
        "--json",
        "--track-predicted",
        "--predicted-hold",
        5,
        "--rope-length-m",
        length,
    )
    assert result.returncode == 0, result.stderr
    tracked = json.loads(result.stdout)
    assert tracked["tracked_images"] == 3 and tracked["track_predicted"]
    assert tracked["rope_length_m"] == pytest.approx(length)
    assert plain["replayed_median_m"] > 0.1
    assert tracked["replayed_median_m"] < 0.01  # the refinement floor on this drawing: 6 mm
    result = replay(tmp_path / "trial.bag", "--rope-length-m", -1)
    assert result.returncode == 2 and "--rope-length-m -1.0" in result.stderr


def test_a_bag_without_the_true_state_is_refused(tmp_path):
    write_bag(tmp_path / "trial.bag", with_truth=False)
    result = replay(tmp_path / "trial.bag")
    assert result.returncode == 1
    assert "has no /rope/state_true messages" in result.stderr
    result = replay(tmp_path / "trial.bag", "--frames", 0)
    assert result.returncode == 2 and "--frames is 0" in result.stderr
