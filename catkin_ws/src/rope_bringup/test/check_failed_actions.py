#!/usr/bin/env python3
"""rostest node for failed_actions.test: the planner's estimate is the true rope moved 6 cm
sideways, so each grasp misses; mppi_node must stop after ~max_failed_actions (3) failures in a
row, having executed nothing and with the arm back up after each miss, and run again on the
next goal once the estimate is right; a goal cleared while the arm is down brings it back up."""

import math
import threading
import time
import unittest

import numpy as np
import rosnode
import rospy
import rostest
import tf2_ros

from rope_common.conversions import numpy_to_rope_state, rope_state_to_numpy
from rope_common.testing import wait_for
from rope_msgs.msg import PlannerStatus, RopeState
from rope_msgs.srv import ResetRope

ANGLE = math.radians(70.0)
DIRECTION = np.array([math.cos(ANGLE), math.sin(ANGLE)])
NORMAL = np.array([-DIRECTION[1], DIRECTION[0]])
# A straight rope: moved along its normal no point comes near the rope itself.
ROPE = np.array([-0.1, 0.0]) + np.linspace(-0.5, 0.5, 65)[:, None] * DIRECTION
GOAL = ROPE - 0.05 * NORMAL
MISS_M = 0.06  # the wrong estimate's offset, three times the grasp's 2 cm capture radius


class FailedActionsTest(unittest.TestCase):
    def setUp(self) -> None:
        self.lock = threading.Lock()
        self.statuses: list[PlannerStatus] = []
        self.offset_m = MISS_M
        self.estimate_pub = rospy.Publisher("/test/rope_state", RopeState, queue_size=1)
        self.goal_pub = rospy.Publisher("/rope/goal", RopeState, queue_size=1, latch=True)
        self.status_sub = rospy.Subscriber(
            "/mppi/status", PlannerStatus, self.on_status, queue_size=100
        )
        self.true_sub = rospy.Subscriber("/rope/state_true", RopeState, self.on_true, queue_size=1)
        wait_for(lambda: self.goal_pub.get_num_connections() > 0, "mppi_node", 120)
        self.tf = tf2_ros.Buffer()
        self.tf_listener = tf2_ros.TransformListener(self.tf)

    def on_status(self, msg: PlannerStatus) -> None:
        with self.lock:
            self.statuses.append(msg)

    def on_true(self, msg: RopeState) -> None:
        """The planner's estimate: the true rope, moved by the current offset along NORMAL."""
        with self.lock:
            offset = self.offset_m
        estimate = rope_state_to_numpy(msg) + offset * NORMAL
        self.estimate_pub.publish(numpy_to_rope_state(estimate, msg.header.stamp))

    def since(self, index: int) -> list[PlannerStatus]:
        with self.lock:
            return list(self.statuses[index:])

    def run_goal(self, what: str) -> tuple[PlannerStatus, list[PlannerStatus]]:
        """Publishes GOAL and waits for the trial it starts to end: its STOPPED status and every
        status since the goal."""
        first = len(self.since(0))
        self.goal_pub.publish(numpy_to_rope_state(GOAL, rospy.Time.now()))
        wait_for(
            lambda: any(s.state == PlannerStatus.STOPPED for s in self.since(first)), what, 180
        )
        statuses = self.since(first)
        return next(s for s in statuses if s.state == PlannerStatus.STOPPED), statuses

    def test_failed_actions_stop_the_trial_and_a_new_goal_runs_again(self) -> None:
        rospy.wait_for_service("/dynamics/rollout", timeout=120)  # no planning failures
        rospy.wait_for_service("/sim/reset", timeout=60)
        reset = rospy.ServiceProxy("/sim/reset", ResetRope)(state=numpy_to_rope_state(ROPE))
        self.assertTrue(reset.success, reset.message)

        stopped, statuses = self.run_goal("STOPPED after the failed actions")
        self.assertIn("3 actions in a row failed", stopped.message)
        self.assertEqual(stopped.step, 0, "an action was executed with an estimate 6 cm off")
        failures = [s for s in statuses if s.state == PlannerStatus.FAILED]
        self.assertEqual(len(failures), 3, [s.message for s in failures])
        for failure in failures:
            self.assertTrue(
                "grasp" in failure.message or "refused" in failure.message, failure.message
            )
        # After each missed grasp the arm went back up out of the camera's view (the ready
        # pose's TCP is 0.5 m or so above the table), not left down over the rope.
        tcp = self.tf.lookup_transform("table", "panda_tcp", rospy.Time(0), rospy.Duration(10.0))
        self.assertGreater(tcp.transform.translation.z, 0.3, tcp.transform.translation)

        # A new goal starts a new count; with the estimate on the rope the actions are executed.
        with self.lock:
            self.offset_m = 0.0
        time.sleep(1.0)
        stopped, _ = self.run_goal("the second goal's trial to end")
        self.assertEqual(stopped.step, 2, stopped.message)
        self.assertIn("max_steps", stopped.message)
        self.assertIn("/mppi_node", rosnode.get_node_names())

        # A goal cleared while the arm is down at the rope (a trial that ends mid-action): the
        # arm stops, lets go and goes back up, so that the next trial starts from there.
        first = len(self.since(0))
        self.goal_pub.publish(numpy_to_rope_state(GOAL, rospy.Time.now()))
        wait_for(lambda: self.tcp_z() < 0.05, "the arm down at the rope", 120)
        self.goal_pub.publish(RopeState())  # no points: no goal
        wait_for(
            lambda: any(s.message == "goal cleared" for s in self.since(first)),
            "mppi_node to confirm the cleared goal",
            30,
        )
        wait_for(lambda: self.tcp_z() > 0.3, "the arm back up after the cleared goal", 60)

    def tcp_z(self) -> float:
        tcp = self.tf.lookup_transform("table", "panda_tcp", rospy.Time(0), rospy.Duration(10.0))
        return tcp.transform.translation.z


if __name__ == "__main__":
    rospy.init_node("check_failed_actions")
    rostest.rosrun("rope_stack_tests", "failed_actions", FailedActionsTest)
