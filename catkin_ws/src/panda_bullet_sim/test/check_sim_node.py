#!/usr/bin/env python3
"""rostest node for sim_node.test (services, topics and the trajectory action of sim_node) and,
with --stretch, for sim_node_stretch.test (a pull that over-stretches the rope)."""

import sys
import time
import unittest

import actionlib
import numpy as np
import rospy
import rostest
from actionlib_msgs.msg import GoalStatus
from sensor_msgs.msg import CameraInfo, Image, JointState
from std_srvs.srv import SetBool
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from rope_common.conversions import numpy_to_rope_state, rope_state_to_numpy
from rope_common.testing import LatestMessages
from rope_msgs.msg import (
    FollowTrajectoryAction,
    FollowTrajectoryActionResult,
    FollowTrajectoryGoal,
    FollowTrajectoryResult,
    RopeState,
)
from rope_msgs.srv import Grasp, Release, ResetRope

JOINTS = [f"panda_joint{i}" for i in range(1, 8)]
READY = [0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4]
# Top-down TCP poses (yaw 0) for the default base at (-0.5, 0, 0), from PandaKinematics'
# inverse kinematics: 0.1 m and 0.01 m above the table at (0.1, 0), and 0.01 m at (0.1, 0.03).
ABOVE = [0.002227, 0.486393, -0.002234, -2.031055, 0.001787, 2.517446, 0.784200]
DOWN = [0.006535, 0.686683, -0.006076, -1.983596, 0.008515, 2.670260, 0.779639]
MOVED = [0.034837, 0.688195, 0.014094, -1.980570, -0.019616, 2.668643, 0.848574]


def trajectory(*waypoints: tuple[list[float], float]) -> FollowTrajectoryGoal:
    goal = FollowTrajectoryGoal()
    goal.trajectory = JointTrajectory(joint_names=JOINTS)
    for positions, t in waypoints:
        goal.trajectory.points.append(
            JointTrajectoryPoint(positions=positions, time_from_start=rospy.Duration(t))
        )
    return goal


class SimNodeTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls) -> None:
        for name in ("/sim/reset", "/panda/gripper/grasp", "/panda/gripper/release"):
            rospy.wait_for_service(name, timeout=60)
        cls.reset = rospy.ServiceProxy("/sim/reset", ResetRope)
        cls.grasp = rospy.ServiceProxy("/panda/gripper/grasp", Grasp)
        cls.release = rospy.ServiceProxy("/panda/gripper/release", Release)
        cls.arm = actionlib.SimpleActionClient("/panda/follow_trajectory", FollowTrajectoryAction)
        # Wall-clock deadlines: on sim time at full speed, 60 simulated seconds pass in a moment
        # while the action client is still connecting.
        deadline = time.monotonic() + 60.0
        while not cls.arm.wait_for_server(rospy.Duration(0.5)):
            assert time.monotonic() < deadline, "no /panda/follow_trajectory within 60 s"
        # Every result the server sends, by goal id, read from the topic itself: rospy's client
        # has once (in CI, beside another rostest) left a goal ACTIVE for 60 s after a pull that
        # the server aborts at once; this tells a result the client missed from one never sent.
        cls.results: dict[str, FollowTrajectoryActionResult] = {}
        cls.results_sub = rospy.Subscriber(
            "/panda/follow_trajectory/result",
            FollowTrajectoryActionResult,
            lambda msg: cls.results.__setitem__(msg.status.goal_id.id, msg),
            queue_size=10,
        )
        cls.topics = LatestMessages(
            {
                topic: (topic, kind)
                for topic, kind in (
                    ("/rope/state_true", RopeState),
                    ("/camera/image_raw", Image),
                    ("/camera/camera_info", CameraInfo),
                    ("/joint_states", JointState),
                )
            }
        )

    def fresh(self, topic: str, timeout_s: float = 30.0):
        """The first message on `topic` after now."""
        return self.topics.fresh(topic, timeout_s)

    def run_trajectory(
        self, goal: FollowTrajectoryGoal, timeout_s: float = 60.0
    ) -> FollowTrajectoryResult:
        self.arm.send_goal(goal)
        start = time.monotonic()
        deadline = start + timeout_s
        resent = False
        while not self.arm.wait_for_result(rospy.Duration(0.05)):
            # rospy's action client can miss the answer to a goal the server refuses at once
            # ("a goal handle that we're not tracking"): a goal still pending after 10 s was
            # never heard of again, and is sent once more.
            state = self.arm.get_state()
            if not resent and state == GoalStatus.PENDING:
                if time.monotonic() - start > 10.0:
                    rospy.logwarn("no answer to the trajectory goal in 10 s: sending it again")
                    self.arm.send_goal(goal)
                    resent = True
            sent = self.results.get(self.arm.gh.comm_state_machine.action_goal.goal_id.id)
            if sent is not None and time.monotonic() - start > 2.0:
                rospy.logwarn(
                    "the server's result (status %d) is on the topic but the client is in state "
                    "%d: taking the topic's",
                    sent.status.status,
                    state,
                )
                return sent.result
            self.assertLess(
                time.monotonic(),
                deadline,
                f"no trajectory result within {timeout_s} s (client state {state}, "
                f"{len(self.results)} results from the server so far)",
            )
        return self.arm.get_result()

    def straight_rope(self) -> np.ndarray:
        """0.8 m along x through (0.1, 0), where the TCP comes down: node 32 lies under it."""
        x = np.linspace(-0.3, 0.5, 65)
        return np.stack([x, np.zeros(65)], axis=1)

    def test_1_reset_and_the_topics(self) -> None:
        answer = self.reset(state=numpy_to_rope_state(self.straight_rope()))
        self.assertTrue(answer.success, answer.message)
        reset_to = rope_state_to_numpy(answer.state)
        np.testing.assert_allclose(reset_to, self.straight_rope(), atol=0.01)
        # A state published before the reset may still be on its way: take one stamped after it.
        msg = self.fresh("/rope/state_true")
        for _ in range(50):
            if msg.header.stamp >= answer.state.header.stamp:
                break
            msg = self.fresh("/rope/state_true")
        self.assertGreaterEqual(msg.header.stamp, answer.state.header.stamp)
        state = rope_state_to_numpy(msg)
        np.testing.assert_allclose(state, self.straight_rope(), atol=0.01)
        image = self.fresh("/camera/image_raw")
        self.assertEqual((image.width, image.height, image.encoding), (640, 480, "rgb8"))
        info = self.fresh("/camera/camera_info")
        self.assertEqual(info.header.frame_id, "camera_optical")
        self.assertAlmostEqual(info.K[0], 525.0)
        joints = self.fresh("/joint_states")
        self.assertEqual(list(joints.name), JOINTS)

    def test_2_grasp_move_release_moves_the_rope(self) -> None:
        self.assertTrue(self.reset(state=numpy_to_rope_state(self.straight_rope())).success)
        now = list(self.fresh("/joint_states").position)
        result = self.run_trajectory(trajectory((now, 0.0), (ABOVE, 2.5), (DOWN, 3.5)))
        self.assertEqual(result.error_code, FollowTrajectoryResult.SUCCESSFUL, result.message)
        grasped = self.grasp(width_m=0.0, force_n=20.0)
        self.assertTrue(grasped.success, grasped.message)
        self.assertEqual(grasped.grasped_node, 32)  # the middle of the rope lies under the TCP
        before = rope_state_to_numpy(self.fresh("/rope/state_true"))
        result = self.run_trajectory(trajectory((DOWN, 0.0), (MOVED, 1.0)))
        self.assertEqual(result.error_code, FollowTrajectoryResult.SUCCESSFUL, result.message)
        self.assertTrue(self.release(width_m=0.08).success)
        self.run_trajectory(trajectory((MOVED, 0.0), (ABOVE, 1.0)))
        after = rope_state_to_numpy(self.fresh("/rope/state_true"))
        moved = after[32] - before[32]
        # Dragged 3 cm sideways along the table (no lift, no dwell, unlike RopeWorld's scripted
        # action, whose 5 mm accuracy its gtest checks): the stretched rope pulls it back a little.
        self.assertGreater(moved[1], 0.015)
        self.assertLess(moved[1], 0.036)
        # Two waypoints interpolated in joint space: the TCP's path bows off the straight line.
        self.assertLess(abs(moved[0]), 0.015)
        # The ends follow far less than the grasped node (friction holds them).
        for end in (0, 64):
            self.assertLess(np.linalg.norm(after[end] - before[end]), 0.5 * np.linalg.norm(moved))

    def test_3_bad_requests_are_answered_and_the_node_keeps_serving(self) -> None:
        short = numpy_to_rope_state(self.straight_rope())
        short.points = short.points[:64]
        answer = self.reset(state=short)
        self.assertFalse(answer.success)
        self.assertIn("ResetRope.state.points has 64 points, expected 65", answer.message)
        far = numpy_to_rope_state(self.straight_rope() + np.array([0.6, 0.0]))
        answer = self.reset(state=far)
        self.assertFalse(answer.success)
        self.assertIn("outside the 1 m workspace", answer.message)
        now = list(self.fresh("/joint_states").position)
        fast = list(now)
        fast[0] += 1.0
        result = self.run_trajectory(trajectory((now, 0.0), (fast, 0.1)))
        self.assertEqual(result.error_code, FollowTrajectoryResult.VELOCITY_LIMIT)
        self.assertIn("panda_joint1 at 10 rad/s", result.message)
        beyond = list(now)
        beyond[3] = 0.5
        result = self.run_trajectory(trajectory((now, 0.0), (beyond, 20.0)))
        self.assertEqual(result.error_code, FollowTrajectoryResult.POSITION_LIMIT)
        self.assertIn("panda_joint4 is 0.5 rad", result.message)
        wrong = trajectory((now, 0.0))
        wrong.trajectory.joint_names = JOINTS[:6]
        result = self.run_trajectory(wrong)
        self.assertEqual(result.error_code, FollowTrajectoryResult.INVALID_JOINTS)
        # Still serving.
        answer = self.reset(seed=4)
        self.assertTrue(answer.success, answer.message)
        self.assertEqual(len(answer.state.points), 65)
        self.fresh("/rope/state_true")

    def test_4_pause_holds_the_world_until_lifted_or_lapsed(self) -> None:
        rospy.wait_for_service("/sim/pause", timeout=30)
        pause = rospy.ServiceProxy("/sim/pause", SetBool)

        def held_still() -> rospy.Time:
            """The clock once what was on its way has arrived; asserts it stands for 1 s."""
            time.sleep(0.3)
            held = rospy.Time.now()
            time.sleep(1.0)
            self.assertEqual(rospy.Time.now(), held, "/clock moved while paused")
            return held

        answer = pause(True)
        self.assertTrue(answer.success, answer.message)
        held = held_still()
        with self.assertRaises(AssertionError):  # nothing is published while paused
            self.fresh("/rope/state_true", timeout_s=1.0)
        self.assertTrue(pause(False).success)
        self.assertGreater(self.fresh("/rope/state_true").header.stamp, held)

        # A pause lapses after ~pause_timeout_s (3 s in sim_node.test): its caller may have died.
        self.assertTrue(pause(True).success)
        held = held_still()
        self.assertGreater(self.fresh("/rope/state_true", timeout_s=10.0).header.stamp, held)

        # No pause while the arm moves; a trajectory sent while paused lifts the pause.
        now = list(self.fresh("/joint_states").position)
        self.arm.send_goal(trajectory((now, 0.0), (ABOVE, 60.0)))
        deadline = time.monotonic() + 30.0
        while self.arm.get_state() != GoalStatus.ACTIVE:
            self.assertLess(time.monotonic(), deadline, "the slow trajectory never became active")
            time.sleep(0.01)
        answer = pause(True)
        self.assertFalse(answer.success)
        self.assertIn("a trajectory is running", answer.message)
        self.arm.cancel_goal()
        self.arm.wait_for_result(rospy.Duration(30.0))
        here = list(self.fresh("/joint_states", timeout_s=10.0).position)
        self.assertTrue(pause(True).success)
        held = held_still()
        # Done well before the pause would lapse (3 s): the trajectory lifted it.
        result = self.run_trajectory(trajectory((here, 0.0), (here, 0.5)), timeout_s=1.5)
        self.assertEqual(result.error_code, FollowTrajectoryResult.SUCCESSFUL, result.message)
        self.assertGreater(rospy.Time.now(), held)


class StretchTest(SimNodeTest):
    """Runs under sim_node_stretch.test, where max_stretch is 0.3 %."""

    test_1_reset_and_the_topics = None
    test_2_grasp_move_release_moves_the_rope = None
    test_3_bad_requests_are_answered_and_the_node_keeps_serving = None
    test_4_pause_holds_the_world_until_lifted_or_lapsed = None

    def test_an_over_stretching_pull_stops_the_arm_and_keeps_the_rope(self) -> None:
        self.assertTrue(self.reset(state=numpy_to_rope_state(self.straight_rope())).success)
        now = list(self.fresh("/joint_states").position)
        result = self.run_trajectory(trajectory((now, 0.0), (ABOVE, 2.5), (DOWN, 3.5)))
        self.assertEqual(result.error_code, FollowTrajectoryResult.SUCCESSFUL, result.message)
        self.assertTrue(self.grasp(width_m=0.0, force_n=20.0).success)
        before = rope_state_to_numpy(self.fresh("/rope/state_true"))
        result = self.run_trajectory(trajectory((DOWN, 0.0), (MOVED, 1.0)))
        self.assertEqual(result.error_code, FollowTrajectoryResult.EXECUTION_FAILED, result.message)
        self.assertIn("rope is stretched to", result.message)
        self.assertTrue(self.release(width_m=0.08).success)
        # Let go, the rope springs back under the limit and stays where it lay: the far halves
        # of the rope are within a few centimetres of where they were, and stay there.
        first = self.fresh("/rope/state_true")
        for _ in range(40):  # about 4 simulated seconds at 10 Hz
            later = self.fresh("/rope/state_true")
        self.assertGreater((later.header.stamp - first.header.stamp).to_sec(), 3.0)
        after = rope_state_to_numpy(later)
        drift = np.linalg.norm(after - before, axis=1)
        self.assertLess(drift[[0, 10, 54, 64]].max(), 0.03, drift)
        self.assertLess(drift.max(), 0.05, drift)


if __name__ == "__main__":
    rospy.init_node("check_sim_node")
    if "--stretch" in sys.argv:
        rostest.rosrun("panda_bullet_sim", "sim_node_stretch", StretchTest)
    else:
        rostest.rosrun("panda_bullet_sim", "sim_node", SimNodeTest)
