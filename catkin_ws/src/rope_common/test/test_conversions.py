"""Tests of rope_common.conversions: round trips and rejection of malformed messages."""

import math

import numpy as np
import pytest
import rospy
from visualization_msgs.msg import Marker

from rope_common.conversions import (
    NUM_POINTS,
    RolloutBatch,
    RopeMessageError,
    action_plan_to_numpy,
    numpy_to_rollout_request,
    numpy_to_rollout_response,
    numpy_to_rope_action,
    numpy_to_rope_state,
    rollout_request_to_numpy,
    rollout_response_to_numpy,
    rope_action_to_numpy,
    rope_state_confidence,
    rope_state_to_numpy,
    validate_rope_state,
)
from rope_common.markers import rope_state_markers
from rope_msgs.msg import ActionPlan, RopeAction
from rope_msgs.srv import RolloutResponse


def straight_rope(offset_m: float = 0.0) -> np.ndarray:
    return np.stack([np.linspace(-0.5, 0.5, NUM_POINTS) + offset_m, np.full(NUM_POINTS, 0.1)], 1)


def test_state_round_trip_keeps_points_stamp_and_frame():
    points = straight_rope()
    msg = numpy_to_rope_state(points, rospy.Time(12, 5))
    assert msg.header.frame_id == "table"
    assert msg.header.stamp == rospy.Time(12, 5)
    assert len(msg.points) == 65 and msg.points[64].x == 0.5
    np.testing.assert_array_equal(rope_state_to_numpy(msg), points)
    assert rope_state_confidence(msg).shape == (0,)


def test_confidence_round_trips():
    confidence = np.linspace(0.0, 1.0, 65)
    msg = numpy_to_rope_state(straight_rope(), confidence=confidence)
    np.testing.assert_allclose(rope_state_confidence(msg), confidence)


@pytest.mark.parametrize(
    "spoil, text",
    [
        (lambda m: m.points.pop(), "state.points has 64 points, expected 65"),
        (lambda m: setattr(m.points[17], "y", math.nan), "state.points[17].y is nan"),
        (lambda m: setattr(m.points[3], "z", math.inf), "state.points[3].z is inf"),
        (lambda m: setattr(m.header, "frame_id", "map"), "frame_id is 'map', expected 'table'"),
        (lambda m: setattr(m, "confidence", [0.5, 0.5]), "confidence has 2 values"),
        (lambda m: setattr(m, "confidence", [1.5] * 65), "confidence[0] is 1.5"),
    ],
)
def test_malformed_state_is_rejected_naming_field_and_value(spoil, text):
    msg = numpy_to_rope_state(straight_rope())
    spoil(msg)
    with pytest.raises(RopeMessageError, match=text.replace("[", r"\[").replace("]", r"\]")):
        rope_state_to_numpy(msg, "state")


def test_leading_slash_frame_is_accepted():
    msg = numpy_to_rope_state(straight_rope())
    msg.header.frame_id = "/table"
    validate_rope_state(msg)


def test_numpy_to_state_rejects_wrong_shape_and_nan():
    with pytest.raises(RopeMessageError, match=r"points has shape \(64, 2\), expected \(65, 2\)"):
        numpy_to_rope_state(np.zeros((64, 2)))
    bad = straight_rope()
    bad[4, 0] = np.inf
    with pytest.raises(RopeMessageError, match=r"points\[4\]\.x is inf"):
        numpy_to_rope_state(bad)


def test_action_round_trip_and_rejections():
    msg = numpy_to_rope_action(32, np.array([0.02, -0.01]))
    node, displacement = rope_action_to_numpy(msg)
    assert node == 32
    np.testing.assert_allclose(displacement, [0.02, -0.01])
    with pytest.raises(RopeMessageError, match="RopeAction.grasp_node is 70, expected 0..64"):
        rope_action_to_numpy(RopeAction(70, 0.0, 0.0))
    with pytest.raises(RopeMessageError, match="RopeAction.displacement_y_m is nan"):
        rope_action_to_numpy(RopeAction(3, 0.0, math.nan))
    with pytest.raises(RopeMessageError, match=r"displacement_m has shape \(3,\)"):
        numpy_to_rope_action(1, np.zeros(3))


def test_action_plan_checks_actions_and_predicted_states():
    plan = ActionPlan(actions=[RopeAction(1, 0.01, 0.0), RopeAction(63, 0.0, 0.02)])
    nodes, displacements, states = action_plan_to_numpy(plan)
    assert nodes.tolist() == [1, 63] and states is None
    np.testing.assert_allclose(displacements[1], [0.0, 0.02])
    plan.predicted_states = [numpy_to_rope_state(straight_rope())]
    with pytest.raises(RopeMessageError, match=r"predicted_states has 1 states, expected 0 or"):
        action_plan_to_numpy(plan)
    plan.predicted_states = []
    plan.actions[1].grasp_node = 65
    with pytest.raises(RopeMessageError, match=r"ActionPlan.actions\[1\].grasp_node is 65"):
        action_plan_to_numpy(plan)


@pytest.fixture
def batch() -> RolloutBatch:
    displacements = np.stack([0.001 * np.arange(6), -0.002 * np.arange(6)], 1).reshape(3, 2, 2)
    return RolloutBatch(
        start=straight_rope(),
        grasp_nodes=np.array([[0, 2], [4, 6], [8, 64]]),
        displacements_m=displacements,
        goal=straight_rope(0.05),
    )


def test_rollout_request_round_trip_is_sequence_major(batch):
    req = numpy_to_rollout_request(batch)
    assert (req.num_sequences, req.horizon) == (3, 2)
    # Action t = 1 of sequence k = 2 sits at k * T + t = 5.
    assert req.grasp_nodes[5] == 64
    assert req.displacements_m[2 * 5 + 1] == pytest.approx(-0.010)
    back = rollout_request_to_numpy(req)
    np.testing.assert_array_equal(back.grasp_nodes, batch.grasp_nodes)
    np.testing.assert_allclose(back.displacements_m, batch.displacements_m, atol=1e-7)
    np.testing.assert_allclose(back.goal, batch.goal)


def test_rollout_goal_is_optional(batch):
    batch.goal = None
    assert rollout_request_to_numpy(numpy_to_rollout_request(batch)).goal is None


@pytest.mark.parametrize(
    "spoil, text",
    [
        (
            lambda r: r.grasp_nodes.pop(),
            r"grasp_nodes has 5 values, expected num_sequences \* horizon = 6",
        ),
        (lambda r: r.displacements_m.append(0.0), "displacements_m has 13 values"),
        (lambda r: r.grasp_nodes.__setitem__(4, 99), r"Rollout.grasp_nodes\[4\] is 99"),
        (lambda r: r.displacements_m.__setitem__(7, math.nan), r"displacements_m\[7\] is nan"),
        (lambda r: setattr(r, "horizon", 0), "Rollout.horizon is 0"),
        (lambda r: setattr(r.goal, "points", r.goal.points[:10]), "goal.points has 10 points"),
    ],
)
def test_malformed_rollout_request_is_rejected(batch, spoil, text):
    req = numpy_to_rollout_request(batch)
    req.grasp_nodes = list(req.grasp_nodes)
    req.displacements_m = list(req.displacements_m)
    spoil(req)
    with pytest.raises(RopeMessageError, match=text):
        rollout_request_to_numpy(req)


def test_rollout_response_round_trip():
    states = np.zeros((2, 3, 65, 2))
    states[1, 2, 7, 1] = 0.125
    resp = numpy_to_rollout_response(np.array([0.5, 0.25]), states)
    # Point 7 after action t = 2 of sequence k = 1: ((1 * 3 + 2) * 65 + 7) * 2 + 1.
    assert resp.predicted_states_m[((1 * 3 + 2) * 65 + 7) * 2 + 1] == 0.125
    costs, back = rollout_response_to_numpy(resp, 2, 3, has_goal=True, with_states=True)
    np.testing.assert_allclose(costs, [0.5, 0.25])
    np.testing.assert_array_equal(back, states)


def test_rollout_response_rejects_failure_and_wrong_lengths():
    with pytest.raises(RopeMessageError, match="Rollout failed: model not loaded"):
        rollout_response_to_numpy(
            RolloutResponse(success=False, message="model not loaded"), 1, 1, True, False
        )
    resp = RolloutResponse(success=True, costs=[1.0])
    with pytest.raises(RopeMessageError, match="costs has 1 values, expected num_sequences = 2"):
        rollout_response_to_numpy(resp, 2, 1, True, False)
    with pytest.raises(RopeMessageError, match="predicted_states_m has 0 values"):
        rollout_response_to_numpy(resp, 1, 1, True, True)
    with pytest.raises(RopeMessageError, match=r"states has shape \(2, 65, 2\)"):
        numpy_to_rollout_response(None, np.zeros((2, 65, 2)))


def test_markers_draw_the_polyline_and_points():
    msg = numpy_to_rope_state(straight_rope())
    markers = rope_state_markers(msg, "goal", width_m=0.02).markers
    assert [m.type for m in markers] == [Marker.LINE_STRIP, Marker.SPHERE_LIST]
    assert all(m.ns == "goal" and m.header.frame_id == "table" for m in markers)
    assert len(markers[0].points) == 65 and markers[0].points[64].x == 0.5
    assert markers[0].scale.x == 0.02
