#!/usr/bin/env python3
"""rostest node for process_faults.test: sim_node stopped while mppi_node executes, and
dynamics_server hung while it plans; each ends in a clear /mppi/status within a bound of wall time
and the loop goes on after SIGCONT."""

import json
import os
import pathlib
import signal
import subprocess
import sys
import tempfile
import threading
import time
import unittest
import xmlrpc.client

import numpy as np
import rosbag
import rosgraph
import rosnode
import rospy
import rostest
from sensor_msgs.msg import JointState

from rope_common.conversions import numpy_to_rope_state, rope_state_to_numpy
from rope_common.testing import wait_for
from rope_msgs.msg import PlannerStatus, RopeState
from rope_msgs.srv import ResetRope

# The straight rope and the goal 5 cm beside it of failed_actions.test (run from this folder).
from check_failed_actions import GOAL, ROPE  # noqa: E402 isort: skip


def pid_of(node: str) -> int:
    uri = rosgraph.Master("/check_process_faults").lookupNode(node)
    code, _, pid = xmlrpc.client.ServerProxy(uri).getPid("/check_process_faults")
    assert code == 1, f"{node} did not give its pid"
    return int(pid)


class ProcessFaultsTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls) -> None:
        cls.lock = threading.Lock()
        cls.silent = False
        cls.statuses: list[tuple[float, PlannerStatus]] = []  # (wall time seen, status)
        cls.estimate_pub = rospy.Publisher("/test/rope_state", RopeState, queue_size=1)
        cls.goal_pub = rospy.Publisher("/rope/goal", RopeState, queue_size=1, latch=True)
        rospy.Subscriber("/mppi/status", PlannerStatus, cls.on_status, queue_size=100)
        rospy.Subscriber("/rope/state_true", RopeState, cls.on_true, queue_size=1)
        wait_for(lambda: cls.goal_pub.get_num_connections() > 0, "mppi_node", 120)
        rospy.wait_for_service("/dynamics/rollout", timeout=120)
        rospy.wait_for_service("/sim/reset", timeout=60)

    @classmethod
    def on_status(cls, msg: PlannerStatus) -> None:
        with cls.lock:
            cls.statuses.append((time.monotonic(), msg))

    @classmethod
    def on_true(cls, msg: RopeState) -> None:
        if not cls.silent:  # the camera and the estimators, as the planner sees them
            estimate = numpy_to_rope_state(rope_state_to_numpy(msg), msg.header.stamp)
            cls.estimate_pub.publish(estimate)

    def since(self, wall: float) -> list[tuple[float, PlannerStatus]]:
        with self.lock:
            return [(t, s) for t, s in self.statuses if t >= wall]

    def first(self, wall: float, predicate) -> tuple[float, PlannerStatus] | None:
        return next(((t, s) for t, s in self.since(wall) if predicate(s)), None)

    def await_state(
        self, wall: float, state: int, what: str, timeout_s: float
    ) -> tuple[float, PlannerStatus]:
        """The first status in ``state`` seen after ``wall``, waiting up to ``timeout_s``."""
        wait_for(lambda: self.first(wall, lambda s: s.state == state), what, timeout_s)
        return self.first(wall, lambda s: s.state == state)

    def start_trial(self) -> float:
        reset = rospy.ServiceProxy("/sim/reset", ResetRope)(state=numpy_to_rope_state(ROPE))
        self.assertTrue(reset.success, reset.message)
        began = time.monotonic()
        self.goal_pub.publish(numpy_to_rope_state(GOAL, rospy.Time.now()))
        return began

    def end_trial(self) -> None:
        self.goal_pub.publish(RopeState())  # no points: the goal is cleared
        wait_for(
            lambda: self.first(time.monotonic() - 1.0, lambda s: s.message == "goal cleared"),
            "the goal cleared",
            30,
        )

    def test_1_simulator_stopped_while_executing_fails_within_the_bound(self) -> None:
        began = self.start_trial()
        self.await_state(began, PlannerStatus.EXECUTING, "an action being executed", 90)
        time.sleep(0.3)  # inside the first trajectory
        sim = pid_of("/sim_node")
        os.kill(sim, signal.SIGSTOP)
        stopped_at = time.monotonic()
        try:
            # Every trajectory of an action is a few seconds long: its duration + 10 s of wall
            # time bounds the wait, with 5 s for the report to come.
            seen, failed = self.await_state(
                stopped_at, PlannerStatus.FAILED, "FAILED with the simulator stopped", 30
            )
            # a trajectory that did not finish, or a gripper call that was not answered
            self.assertRegex(failed.message, "not executed|did not answer", failed.message)
            self.assertLess(seen - stopped_at, 25.0, failed.message)
        finally:
            os.kill(sim, signal.SIGCONT)
        continued_at = time.monotonic()
        # The loop goes on once the simulator runs again: another action is executed.
        self.await_state(
            continued_at, PlannerStatus.EXECUTING, "an action executed after SIGCONT", 90
        )
        self.end_trial()

    def test_2_dynamics_server_hung_ends_the_trial_after_the_outage_bound(self) -> None:
        dynamics = pid_of("/dynamics_server")
        os.kill(dynamics, signal.SIGSTOP)
        try:
            began = self.start_trial()
            # ~rollout_timeout_s 3 s per call, ~max_planning_outage_s 6 s: STOPPED in about 10 s.
            _, stopped = self.await_state(
                began, PlannerStatus.STOPPED, "STOPPED with the dynamics server hung", 40
            )
            self.assertIn("~max_planning_outage_s", stopped.message)
            self.assertIn("did not answer within 3 s of wall time", stopped.message)
            failures = [s for _, s in self.since(began) if s.state == PlannerStatus.FAILED]
            self.assertGreaterEqual(len(failures), 2, [s.message for s in failures])
        finally:
            os.kill(dynamics, signal.SIGCONT)
        # Continued, the server answers again and a new goal is planned and executed.
        began = self.start_trial()
        self.await_state(
            began,
            PlannerStatus.EXECUTING,
            "an action executed after the dynamics server was continued",
            90,
        )
        self.assertIn("/mppi_node", rosnode.get_node_names())
        self.end_trial()

    def test_3_silent_camera_is_reported_stale_and_planning_resumes(self) -> None:
        began = self.start_trial()
        self.await_state(began, PlannerStatus.EXECUTING, "an action being executed", 90)
        type(self).silent = True  # no state for 5 s, from during an action
        silent_at = time.monotonic()
        try:
            seen, stale = self.await_state(silent_at, PlannerStatus.STALE, "STALE, no states", 30)
            self.assertIn("~stale_after_s", stale.message)
            time.sleep(max(0.0, 5.0 - (time.monotonic() - silent_at)))
            # Nothing was planned on the last state while it was silent.
            planned = [s for t, s in self.since(seen) if s.state == PlannerStatus.PLANNING]
            self.assertEqual(planned, [], "planned on a stale state")
        finally:
            type(self).silent = False
        back_at = time.monotonic()
        self.await_state(back_at, PlannerStatus.PLANNING, "planning once states come again", 30)
        self.end_trial()

    def test_4_ctrl_c_of_run_trial_clears_the_goal_and_closes_the_bag(self) -> None:
        joints = {}
        rospy.Subscriber("/joint_states", JointState, lambda m: joints.update(last=m), queue_size=1)
        with tempfile.TemporaryDirectory() as tmp:
            start, goal, bag = (pathlib.Path(tmp) / n for n in ("start.json", "goal.json", "t.bag"))
            start.write_text(json.dumps({"points_m": ROPE.tolist()}))
            goal.write_text(json.dumps({"points_m": GOAL.tolist()}))
            command = [sys.executable, "-m", "rope_bringup.trial_runner", "--start-state"]
            command += [str(start), "--goal-state", str(goal), "--steps", "10", "--bag", str(bag)]
            began = time.monotonic()
            trial = subprocess.Popen(command, stderr=subprocess.PIPE, text=True)
            try:
                self.await_state(began, PlannerStatus.EXECUTING, "run_trial's first action", 90)
                time.sleep(0.5)  # inside the action
                trial.send_signal(signal.SIGINT)
                interrupted_at = time.monotonic()
                _, err = trial.communicate(timeout=30)
            finally:
                if trial.poll() is None:
                    trial.kill()
            self.assertEqual(trial.returncode, 130, err)
            cleared = self.first(interrupted_at, lambda s: s.message == "goal cleared")
            self.assertIsNotNone(cleared, err)
            self.assertLess(cleared[0] - interrupted_at, 2.0, err)
            # The arm stopped: no action after the goal was cleared, and the joints stand still.
            time.sleep(3.0)
            after = [s for t, s in self.since(cleared[0]) if s.state == PlannerStatus.EXECUTING]
            self.assertEqual(after, [], "an action after the goal was cleared")
            first = np.array(joints["last"].position)
            time.sleep(1.0)
            np.testing.assert_allclose(np.array(joints["last"].position), first, atol=1e-6)
            # The bag is closed and readable, with the trial's statuses in it.
            with rosbag.Bag(str(bag)) as recorded:
                topics = recorded.get_type_and_topic_info().topics
            self.assertIn("/mppi/status", topics)
            self.assertIn("interrupted", err)


if __name__ == "__main__":
    rospy.init_node("check_process_faults")
    rostest.rosrun("rope_bringup", "process_faults", ProcessFaultsTest)
