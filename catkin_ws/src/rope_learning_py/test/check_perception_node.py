#!/usr/bin/env python3
"""rostest node for perception_node.test."""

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


def direction_agnostic_dev(a: np.ndarray, b: np.ndarray) -> float:
    return min(np.linalg.norm(a - b, axis=1).mean(), np.linalg.norm(a - b[::-1], axis=1).mean())


class PerceptionNodeTest(unittest.TestCase):
    def setUp(self) -> None:
        rospy.wait_for_service("/sim/reset", timeout=60)
        self.topics = LatestMessages(
            {
                "image": ("/camera/image_topdown", Image),
                "truth": ("/rope/state_true", RopeState),
                "coarse": ("/rope/state_coarse", RopeState),
            }
        )
        self.errors = ErrorReports("/perception")
        self.predicted = rospy.Publisher(
            "/rope/state_predicted", RopeState, queue_size=2, latch=True
        )
        self.images = rospy.Publisher("/camera/image_topdown", Image, queue_size=2)

    def check_coarse_to_fine_tracking(self, truth: np.ndarray) -> None:
        """Tracking mode of a coarse_to_fine model: a predicted state 30 cm off the rope seeds the
        coarse level, so the refinement steps crop where the prediction is (off the rope, on bare
        table) and the estimate leaves the rope the coarse head finds. (From a prediction 12 cm
        off, the refinement finds its way back to the rope.)"""
        offset = truth + np.array([0.0, -0.3])
        self.predicted.publish(numpy_to_rope_state(offset, self.topics.fresh("image").header.stamp))
        deadline = time.monotonic() + 30
        while True:
            tracked = rope_state_to_numpy(self.topics.fresh("coarse"))
            if direction_agnostic_dev(tracked, truth) > 0.15:
                break
            self.assertLess(time.monotonic(), deadline, "the predicted state is never used")
        rospy.loginfo(
            "tracking from a prediction 30 cm off: %.4f m from it, %.4f m from the truth",
            direction_agnostic_dev(tracked, offset),
            direction_agnostic_dev(tracked, truth),
        )

    def check_dense_tracking(self, truth: np.ndarray) -> None:
        """Tracking mode of a dense model: the predicted state sets which end comes first, in
        either ordering, and the estimate stays on the rope."""
        for ordered in (truth[::-1].copy(), truth):
            stamp = self.topics.fresh("image").header.stamp
            self.predicted.publish(numpy_to_rope_state(ordered, stamp))
            deadline = time.monotonic() + 30
            while True:
                tracked = rope_state_to_numpy(self.topics.fresh("coarse"))
                if np.linalg.norm(tracked - ordered, axis=1).mean() < 0.04:
                    break
                self.assertLess(time.monotonic(), deadline, "the predicted ordering is not used")
        rospy.loginfo("tracking: the estimate follows the predicted state's ordering both ways")

    def test_estimates_tracks_and_drops_a_malformed_image(self):
        x = np.linspace(-0.3, 0.4, 65)
        rope = np.stack([x, 0.15 * np.sin(6 * x) + 0.05], 1)
        self.assertTrue(
            rospy.ServiceProxy("/sim/reset", ResetRope)(state=numpy_to_rope_state(rope)).success
        )
        truth_msg, image = self.topics.frame_after_reset(rope)
        truth = rope_state_to_numpy(truth_msg)
        deadline = time.monotonic() + 60.0
        # The estimate of that image or a later one: the node may still be working through a
        # frame from before the reset (its estimate carries that frame's stamp).
        coarse = self.topics.fresh("coarse")
        while coarse.header.stamp < image.header.stamp:
            self.assertLess(time.monotonic(), deadline, "no estimate of a frame after the reset")
            coarse = self.topics.fresh("coarse")
        self.assertEqual(len(coarse.points), 65)
        self.assertEqual(coarse.header.frame_id, "table")
        estimate = rope_state_to_numpy(coarse)
        deviation = direction_agnostic_dev(estimate, truth)
        rospy.loginfo("coarse-head estimate: average deviation %.4f m from the truth", deviation)
        self.assertLess(deviation, 0.04)

        if rospy.get_param("/perception/model_kind") == "dense":
            self.check_dense_tracking(truth)
        else:
            self.check_coarse_to_fine_tracking(truth)
        # Without a prediction for the frame (one stamped far from it), the coarse head again.
        later = self.topics.fresh("image").header.stamp + rospy.Duration(10000)
        offset = truth + np.array([0.0, -0.3])
        self.predicted.publish(numpy_to_rope_state(offset, later))
        deadline = time.monotonic() + 30
        while (
            direction_agnostic_dev(rope_state_to_numpy(self.topics.fresh("coarse")), truth) > 0.04
        ):
            self.assertLess(time.monotonic(), deadline, "a stale prediction is still used")

        bad = Image(height=80, width=100, encoding="rgb8", step=300, data=bytes(80 * 300))
        self.errors.wait_for("size 100x80", lambda: self.images.publish(bad))
        bad_encoding = Image(
            height=224, width=224, encoding="mono8", step=224, data=bytes(224 * 224)
        )
        self.errors.wait_for("'mono8'", lambda: self.images.publish(bad_encoding), timeout_s=30)
        self.topics.fresh("coarse")  # still serving


if __name__ == "__main__":
    rospy.init_node("check_perception_node")
    rostest.rosrun("rope_learning_py", "perception_node", PerceptionNodeTest)
