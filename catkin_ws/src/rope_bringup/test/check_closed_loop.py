#!/usr/bin/env python3
"""rostest node for closed_loop.test: a recorded 5-step trial on the whole stack toward a nearby
goal, during which dynamics_server is killed (and respawned), and a malformed goal."""

import json
import os
import subprocess
import sys
import tempfile
import threading
import unittest

import numpy as np
import rosbag
import rosnode
import rospy
import rostest

from rope_bringup import goals, trial_analysis
from rope_common.conversions import numpy_to_rope_state
from rope_common.testing import wait_for
from rope_msgs.msg import PlannerStatus, RopeState

START_SEED = 3


def nearby_goal() -> np.ndarray:
    """The start rope with its first half moved 20 cm sideways, fading out towards the middle."""
    start = goals.goal_from_seed(START_SEED)
    weight = np.clip(1.5 - np.arange(65) / 32.0, 0.0, 1.0)[:, None]
    return start + weight * np.array([0.0, 0.20])


class ClosedLoopTest(unittest.TestCase):
    def setUp(self) -> None:
        self.lock = threading.Lock()
        self.statuses: list[PlannerStatus] = []
        self.sub = rospy.Subscriber("/mppi/status", PlannerStatus, self.on_status, queue_size=100)
        wait_for(lambda: self.sub.get_num_connections() > 0, "mppi_node's status", 120)

    def tearDown(self) -> None:
        self.sub.unregister()

    def on_status(self, msg: PlannerStatus) -> None:
        with self.lock:
            self.statuses.append(msg)

    def seen(self, predicate) -> PlannerStatus | None:
        with self.lock:
            return next((s for s in self.statuses if predicate(s)), None)

    def test_1_malformed_goal_is_rejected_with_the_reason(self) -> None:
        pub = rospy.Publisher("/rope/goal", RopeState, queue_size=1, latch=True)
        bad = numpy_to_rope_state(nearby_goal(), rospy.Time.now())
        bad.points = bad.points[:64]
        wait_for(lambda: pub.get_num_connections() > 0, "mppi_node subscribing /rope/goal", 60)
        pub.publish(bad)
        wait_for(lambda: self.seen(lambda s: "goal rejected" in s.message), "the rejection", 30)
        rejection = self.seen(lambda s: "goal rejected" in s.message)
        self.assertEqual(rejection.state, PlannerStatus.FAILED)
        self.assertIn("64", rejection.message)
        pub.unregister()
        self.assertIn("/mppi_node", rosnode.get_node_names())
        # run_trial refuses a goal beyond the workspace before it resets anything.
        with tempfile.TemporaryDirectory() as tmp:
            goal_file = os.path.join(tmp, "goal.json")
            with open(goal_file, "w") as f:
                json.dump({"points_m": (nearby_goal() + [0.0, 0.3]).tolist()}, f)
            command = [sys.executable, "-m", "rope_bringup.trial_runner"]
            command += ["--start-seed", str(START_SEED), "--goal-state", goal_file]
            command += ["--steps", "5", "--bag", os.path.join(tmp, "t.bag")]
            done = subprocess.run(command, capture_output=True, text=True, timeout=120)
            self.assertFalse(os.path.exists(os.path.join(tmp, "t.bag")))
        self.assertEqual(done.returncode, 1, done.stderr)
        self.assertIn("outside the workspace", done.stderr)

    def test_2_trial_closes_the_loop_and_survives_a_dynamics_restart(self) -> None:
        with tempfile.TemporaryDirectory() as tmp:
            goal_file = os.path.join(tmp, "goal.json")
            bag_path = os.path.join(tmp, "trial.bag")
            with open(goal_file, "w") as f:
                json.dump({"points_m": nearby_goal().tolist()}, f)
            command = [sys.executable, "-m", "rope_bringup.trial_runner"]
            command += ["--start-seed", str(START_SEED), "--goal-state", goal_file]
            command += ["--steps", "5", "--bag", bag_path, "--timeout", "420"]
            trial = subprocess.Popen(command, stderr=subprocess.PIPE, text=True)
            try:
                # Once the first action has been executed, kill the dynamics server mid-trial.
                wait_for(
                    lambda: self.seen(lambda s: s.step >= 1) is not None, "the first action", 300
                )
                killed_at = rospy.Time.now()
                _, failed = rosnode.kill_nodes(["/dynamics_server"])
                self.assertEqual(failed, [])
                wait_for(
                    lambda: self.seen(
                        lambda s: s.header.stamp >= killed_at
                        and s.state == PlannerStatus.FAILED
                        and "dynamics/rollout" in s.message
                    )
                    is not None,
                    "the planner reporting the missing dynamics server",
                    120,
                )
                _, err = trial.communicate(timeout=480)
            finally:
                if trial.poll() is None:
                    trial.kill()
            self.assertEqual(trial.returncode, 0, err)
            self.assertIn("/mppi_node", rosnode.get_node_names())
            # Planning went on after the restart: plans were made after the failure.
            failure = self.seen(
                lambda s: s.state == PlannerStatus.FAILED and "dynamics/rollout" in s.message
            )
            self.assertIsNotNone(
                self.seen(
                    lambda s: s.header.stamp > failure.header.stamp
                    and s.state == PlannerStatus.EXECUTING
                ),
                "no action was executed after the dynamics server came back",
            )
            # The bag is readable and holds the trial.
            with rosbag.Bag(bag_path) as bag:
                counts = bag.get_type_and_topic_info().topics
            for topic in [
                "/camera/image_topdown",
                "/rope/state",
                "/rope/state_true",
                "/rope/goal",
                "/mppi/plan",
                "/mppi/status",
                "/joint_states",
                "/executor/action",
            ]:
                self.assertIn(topic, counts, f"{topic} not recorded")
                self.assertGreater(counts[topic].message_count, 0)
            self.check_executed_actions(bag_path)
            curve = trial_analysis.analyze_bag(bag_path)
            self.assertEqual(curve.outcome, "STOPPED")
            self.assertEqual(curve.steps[0], 0)
            self.assertEqual(curve.steps[-1], 5)
            print(f"L(t), true state: {np.round(curve.true_m, 4).tolist()} m", file=sys.stderr)
            self.assertLess(curve.true_m[-1], curve.true_m[0], "L did not decrease in 5 steps")

    def check_executed_actions(self, bag_path: str) -> None:
        """One executor/action per executed action: a path on the ROS clock that goes down to the
        rope, moves the grasped point by the plan's displacement between the grasp and the
        release, and comes back up."""
        with rosbag.Bag(bag_path) as bag:
            executed = [m for _, m, _ in bag.read_messages(topics=["/executor/action"])]
        steps = [m.step for m in executed]
        self.assertEqual(steps, sorted(set(steps)), "one executor/action per executed action")
        self.assertEqual(steps[-1], len(steps) - 1 + steps[0])
        for m in executed:
            t = np.array(m.time_s)
            tcp = np.array([[p.x, p.y, p.z] for p in m.tcp_m])
            self.assertEqual(len(t), len(tcp))
            self.assertTrue(np.all(np.diff(t) > 0), "times must increase")
            self.assertLess(0.0, m.grasp_time_s)
            self.assertLess(m.grasp_time_s, m.release_time_s)
            self.assertLessEqual(m.release_time_s, t[-1])
            at = [tcp[np.searchsorted(t, x) - 1] for x in (m.grasp_time_s, m.release_time_s)]
            moved = at[1][:2] - at[0][:2]
            planned = [m.action.displacement_x_m, m.action.displacement_y_m]
            np.testing.assert_allclose(moved, planned, atol=1e-3)
            self.assertLess(abs(at[0][2] - 0.006), 2e-3, "grasped at the rope's axis")
            self.assertGreater(tcp[0, 2], 0.05, "starts high above the rope")
            self.assertGreater(tcp[-1, 2], 0.05, "ends high above the rope")


if __name__ == "__main__":
    rospy.init_node("check_closed_loop")
    rostest.rosrun("rope_stack_tests", "closed_loop", ClosedLoopTest)
