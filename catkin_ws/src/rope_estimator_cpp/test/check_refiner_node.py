#!/usr/bin/env python3
"""rostest node for refiner_node.test."""

import math
import time
import unittest

import numpy as np
import rospy
import rostest
from sensor_msgs.msg import Image

from rope_common.conversions import numpy_to_rope_state, rope_state_to_numpy
from rope_common.testing import ErrorReports, LatestMessages
from rope_msgs.msg import RopeState
from rope_msgs.srv import ResetRope


class RefinerNodeTest(unittest.TestCase):
    def setUp(self) -> None:
        rospy.wait_for_service("/sim/reset", timeout=60)
        self.topics = LatestMessages(
            {
                "image": ("/camera/image_topdown", Image),
                "truth": ("/rope/state_true", RopeState),
                "refined": ("/rope/state", RopeState),
            }
        )
        self.errors = ErrorReports("/refiner")
        self.coarse = rospy.Publisher("/rope/state_coarse", RopeState, queue_size=5)
        deadline = time.monotonic() + 30
        while self.coarse.get_num_connections() == 0:
            self.assertLess(time.monotonic(), deadline, "refiner_node does not subscribe")
            time.sleep(0.05)

    def test_refines_a_coarse_estimate_toward_the_truth_and_drops_a_bad_one(self):
        x = np.linspace(-0.3, 0.5, 65)
        rope = np.stack([x, 0.12 * np.sin(5 * x)], 1)
        self.assertTrue(
            rospy.ServiceProxy("/sim/reset", ResetRope)(state=numpy_to_rope_state(rope)).success
        )
        truth_msg, image = self.topics.frame_after_reset(rope)
        truth = rope_state_to_numpy(truth_msg)
        coarse = truth + np.array([0.012, -0.009])  # 1.5 cm off
        msg = numpy_to_rope_state(coarse, image.header.stamp)
        self.coarse.publish(msg)
        refined = self.topics.fresh("refined")
        self.assertEqual(len(refined.confidence), 65)
        before = np.linalg.norm(coarse - truth, axis=1).mean()
        after = np.linalg.norm(rope_state_to_numpy(refined) - truth, axis=1).mean()
        rospy.loginfo(
            "average deviation from the truth: coarse %.4f m, refined %.4f m", before, after
        )
        self.assertLess(after, 0.6 * before, (before, after))
        # Warm start: later frames keep being refined without new coarse states.
        self.topics.fresh("refined")
        bad = numpy_to_rope_state(coarse, image.header.stamp)
        bad.points[10].y = math.nan
        self.errors.wait_for(
            "rope/state_coarse.points[10].y is nan", lambda: self.coarse.publish(bad)
        )
        self.coarse.publish(msg)  # a valid one again: the node goes on refining
        self.topics.fresh("refined")

    def test_stale_without_coarse_states_and_back_when_they_return(self):
        truth = rope_state_to_numpy(self.topics.fresh("truth"))
        image = self.topics.fresh("image")
        self.coarse.publish(numpy_to_rope_state(truth, image.header.stamp))
        self.topics.fresh("refined")
        # No coarse state for longer than ~stale_after_s (1 s of wall time): after that second,
        # frames keep coming but no refined state is published from the refined state alone.
        time.sleep(1.5)
        self.topics.fresh("image")
        with self.assertRaises(AssertionError):
            self.topics.fresh("refined", timeout_s=1.5)
        # A coarse state again: refined states again.
        image = self.topics.fresh("image")
        self.coarse.publish(numpy_to_rope_state(truth, image.header.stamp))
        self.topics.fresh("refined")


if __name__ == "__main__":
    rospy.init_node("check_refiner_node")
    rostest.rosrun("rope_estimator_cpp", "refiner_node", RefinerNodeTest)
