"""Conversions between rope_msgs messages and numpy, with the validation every node applies.

A rope state is 65 points (64 segments, node 0 at one end) in metres in the ``table`` frame. A
malformed message raises :class:`RopeMessageError`, whose text names the field and the value, so a
node can log it, drop the message and keep serving.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import rospy
from geometry_msgs.msg import Point

from rope_msgs.msg import ActionPlan, RopeAction, RopeState
from rope_msgs.srv import RolloutRequest, RolloutResponse

NUM_POINTS = 65
TABLE_FRAME = "table"


class RopeMessageError(ValueError):
    """A message that breaks the rope_msgs conventions; the text names the field and the value."""


@dataclass
class RolloutBatch:
    """K action sequences of T steps from one start state as numpy arrays (Rollout's content)."""

    start: np.ndarray  # (65, 2) metres, table
    grasp_nodes: np.ndarray  # (K, T) int, 0..64
    displacements_m: np.ndarray  # (K, T, 2) metres, table
    goal: np.ndarray | None = None  # (65, 2) or None
    return_states: bool = False

    @property
    def num_sequences(self) -> int:
        return int(self.grasp_nodes.shape[0])

    @property
    def horizon(self) -> int:
        return int(self.grasp_nodes.shape[1])


def _check_finite(value: float, field: str) -> None:
    if not math.isfinite(value):
        raise RopeMessageError(f"{field} is {value}, expected a finite number")


def _check_grasp_node(node: int, field: str) -> None:
    if not 0 <= node < NUM_POINTS:
        raise RopeMessageError(f"{field} is {node}, expected 0..{NUM_POINTS - 1}")


def _check_all_finite(values: np.ndarray, field: str) -> None:
    bad = np.flatnonzero(~np.isfinite(values.reshape(-1)))
    if bad.size:
        raise RopeMessageError(
            f"{field}[{bad[0]}] is {values.reshape(-1)[bad[0]]}, expected a finite number"
        )


def validate_rope_state(msg: RopeState, field: str = "RopeState") -> None:
    """Raise RopeMessageError unless ``msg`` has 65 finite points in frame ``table`` and 0 or 65
    confidences in [0, 1]. ``field`` names the message in the error, e.g. ``"Rollout.goal"``."""
    if msg.header.frame_id.lstrip("/") != TABLE_FRAME:
        raise RopeMessageError(
            f"{field}.header.frame_id is '{msg.header.frame_id}', expected '{TABLE_FRAME}'"
        )
    if len(msg.points) != NUM_POINTS:
        raise RopeMessageError(
            f"{field}.points has {len(msg.points)} points, expected {NUM_POINTS}"
        )
    for i, point in enumerate(msg.points):
        for axis in ("x", "y", "z"):
            _check_finite(getattr(point, axis), f"{field}.points[{i}].{axis}")
    if len(msg.confidence) not in (0, NUM_POINTS):
        raise RopeMessageError(
            f"{field}.confidence has {len(msg.confidence)} values, expected 0 or {NUM_POINTS}"
        )
    for i, c in enumerate(msg.confidence):
        if not 0.0 <= c <= 1.0:
            raise RopeMessageError(f"{field}.confidence[{i}] is {c}, expected a value in [0, 1]")


def rope_state_to_numpy(msg: RopeState, field: str = "RopeState") -> np.ndarray:
    """Validate ``msg`` and return its points as a (65, 2) float64 array (x, y in metres, table)."""
    validate_rope_state(msg, field)
    return np.array([(p.x, p.y) for p in msg.points], dtype=np.float64)


def rope_state_confidence(msg: RopeState, field: str = "RopeState") -> np.ndarray:
    """Validate ``msg`` and return its confidence: shape (0,) or (65,)."""
    validate_rope_state(msg, field)
    return np.asarray(msg.confidence, dtype=np.float64)


def numpy_to_rope_state(
    points: np.ndarray,
    stamp: rospy.Time | None = None,
    confidence: np.ndarray | None = None,
) -> RopeState:
    """Build a RopeState (frame ``table``, z = 0) from a (65, 2) array in metres.

    Raises RopeMessageError for another shape, a non-finite point or a bad confidence."""
    points = np.asarray(points, dtype=np.float64)
    if points.shape != (NUM_POINTS, 2):
        raise RopeMessageError(f"points has shape {points.shape}, expected ({NUM_POINTS}, 2)")
    msg = RopeState()
    msg.header.stamp = stamp if stamp is not None else rospy.Time(0)
    msg.header.frame_id = TABLE_FRAME
    msg.points = [Point(float(x), float(y), 0.0) for x, y in points]
    if confidence is not None:
        msg.confidence = [float(c) for c in np.asarray(confidence).reshape(-1)]
    validate_rope_state(msg, "points")
    return msg


def rope_action_to_numpy(msg: RopeAction, field: str = "RopeAction") -> tuple[int, np.ndarray]:
    """Validate an action and return (grasp node, displacement (2,) in metres)."""
    _check_grasp_node(msg.grasp_node, f"{field}.grasp_node")
    _check_finite(msg.displacement_x_m, f"{field}.displacement_x_m")
    _check_finite(msg.displacement_y_m, f"{field}.displacement_y_m")
    return int(msg.grasp_node), np.array([msg.displacement_x_m, msg.displacement_y_m])


def numpy_to_rope_action(grasp_node: int, displacement_m: np.ndarray) -> RopeAction:
    """Build a validated RopeAction from a node index and a (2,) displacement in metres."""
    displacement_m = np.asarray(displacement_m, dtype=np.float64)
    if displacement_m.shape != (2,):
        raise RopeMessageError(f"displacement_m has shape {displacement_m.shape}, expected (2,)")
    _check_grasp_node(int(grasp_node), "grasp_node")
    msg = RopeAction(int(grasp_node), float(displacement_m[0]), float(displacement_m[1]))
    rope_action_to_numpy(msg, "action")
    return msg


def action_plan_to_numpy(msg: ActionPlan) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Validate a plan and return (nodes (N,), displacements (N, 2), predicted states (N, 65, 2)
    or None when the plan carries none)."""
    n = len(msg.actions)
    nodes = np.zeros(n, dtype=np.int64)
    displacements = np.zeros((n, 2))
    for i, action in enumerate(msg.actions):
        nodes[i], displacements[i] = rope_action_to_numpy(action, f"ActionPlan.actions[{i}]")
    _check_finite(msg.predicted_cost, "ActionPlan.predicted_cost")
    if not msg.predicted_states:
        return nodes, displacements, None
    if len(msg.predicted_states) != n:
        raise RopeMessageError(
            f"ActionPlan.predicted_states has {len(msg.predicted_states)} states, "
            f"expected 0 or one per action ({n})"
        )
    states = np.stack(
        [
            rope_state_to_numpy(s, f"ActionPlan.predicted_states[{i}]")
            for i, s in enumerate(msg.predicted_states)
        ]
    )
    return nodes, displacements, states


def _check_length(actual: int, expected: int, field: str, rule: str) -> None:
    if actual != expected:
        raise RopeMessageError(f"{field} has {actual} values, expected {rule} = {expected}")


def rollout_request_to_numpy(req: RolloutRequest) -> RolloutBatch:
    """Validate a Rollout request (lengths against num_sequences and horizon, node range,
    finiteness, the start and the optional goal) and unpack it."""
    k, t = int(req.num_sequences), int(req.horizon)
    if k == 0:
        raise RopeMessageError("Rollout.num_sequences is 0, expected at least 1")
    if t == 0:
        raise RopeMessageError("Rollout.horizon is 0, expected at least 1")
    _check_length(len(req.grasp_nodes), k * t, "Rollout.grasp_nodes", "num_sequences * horizon")
    _check_length(
        len(req.displacements_m),
        k * t * 2,
        "Rollout.displacements_m",
        "num_sequences * horizon * 2",
    )
    start = rope_state_to_numpy(req.start, "Rollout.start")
    goal = rope_state_to_numpy(req.goal, "Rollout.goal") if req.goal.points else None
    nodes = np.asarray(req.grasp_nodes, dtype=np.int64)
    bad = np.flatnonzero((nodes < 0) | (nodes >= NUM_POINTS))
    if bad.size:
        _check_grasp_node(int(nodes[bad[0]]), f"Rollout.grasp_nodes[{bad[0]}]")
    displacements = np.asarray(req.displacements_m, dtype=np.float64)
    _check_all_finite(displacements, "Rollout.displacements_m")
    return RolloutBatch(
        start=start,
        grasp_nodes=nodes.reshape(k, t),
        displacements_m=displacements.reshape(k, t, 2),
        goal=goal,
        return_states=bool(req.return_states),
    )


def numpy_to_rollout_request(batch: RolloutBatch) -> RolloutRequest:
    """Pack a batch into a Rollout request, validating it as a server would."""
    nodes = np.asarray(batch.grasp_nodes)
    displacements = np.asarray(batch.displacements_m, dtype=np.float64)
    if nodes.ndim != 2 or nodes.size == 0:
        raise RopeMessageError(f"grasp_nodes has shape {nodes.shape}, expected (K, T), K, T >= 1")
    if displacements.shape != nodes.shape + (2,):
        raise RopeMessageError(
            f"displacements_m has shape {displacements.shape}, expected {nodes.shape + (2,)}"
        )
    req = RolloutRequest()
    req.start = numpy_to_rope_state(batch.start)
    if batch.goal is not None:
        req.goal = numpy_to_rope_state(batch.goal)
    req.num_sequences, req.horizon = nodes.shape
    req.grasp_nodes = nodes.reshape(-1).astype(np.int16).tolist()
    req.displacements_m = displacements.reshape(-1).astype(np.float32).tolist()
    req.return_states = bool(batch.return_states)
    rollout_request_to_numpy(req)
    return req


def numpy_to_rollout_response(
    costs: np.ndarray | None, states: np.ndarray | None = None
) -> RolloutResponse:
    """A successful Rollout answer from costs (K,) and optional states (K, T, 65, 2) in metres."""
    resp = RolloutResponse(success=True, message="")
    if costs is not None:
        costs = np.asarray(costs, dtype=np.float64).reshape(-1)
        _check_all_finite(costs, "costs")
        resp.costs = costs.astype(np.float32).tolist()
    if states is not None:
        states = np.asarray(states, dtype=np.float64)
        if states.ndim != 4 or states.shape[2:] != (NUM_POINTS, 2):
            raise RopeMessageError(
                f"states has shape {states.shape}, expected (K, T, {NUM_POINTS}, 2)"
            )
        _check_all_finite(states, "states")
        resp.predicted_states_m = states.reshape(-1).astype(np.float32).tolist()
    return resp


def rollout_response_to_numpy(
    resp: RolloutResponse, num_sequences: int, horizon: int, has_goal: bool, with_states: bool
) -> tuple[np.ndarray, np.ndarray | None]:
    """Validate a Rollout answer to a request of K sequences of T steps and return
    (costs (K,) or (0,), states (K, T, 65, 2) or None). A failed answer raises with its message."""
    if not resp.success:
        raise RopeMessageError(f"Rollout failed: {resp.message}")
    k, t = num_sequences, horizon
    _check_length(
        len(resp.costs),
        k if has_goal else 0,
        "Rollout.costs",
        "num_sequences" if has_goal else "0 without a goal",
    )
    expected_states = k * t * NUM_POINTS * 2 if with_states else 0
    _check_length(
        len(resp.predicted_states_m),
        expected_states,
        "Rollout.predicted_states_m",
        "num_sequences * horizon * 65 * 2" if with_states else "0 without return_states",
    )
    costs = np.asarray(resp.costs, dtype=np.float64)
    _check_all_finite(costs, "Rollout.costs")
    if not with_states:
        return costs, None
    states = np.asarray(resp.predicted_states_m, dtype=np.float64)
    _check_all_finite(states, "Rollout.predicted_states_m")
    return costs, states.reshape(k, t, NUM_POINTS, 2)
