#!/usr/bin/env python3
"""rostest node for refiner_node_tracking.test."""

import math
import threading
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

HOLD_S = 2.0  # ~predicted_hold_s in the launch file


def deviation(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(a - b, axis=1).mean())


class RefinerTrackingTest(unittest.TestCase):
    def setUp(self) -> None:
        rospy.wait_for_service("/sim/reset", timeout=60)
        self.topics = LatestMessages(
            {"truth": ("/rope/state_true", RopeState), "refined": ("/rope/state", RopeState)}
        )
        self.errors = ErrorReports("/refiner")
        self.coarse_pub = rospy.Publisher("/rope/state_coarse", RopeState, queue_size=5)
        self.predicted_pub = rospy.Publisher("/rope/state_predicted", RopeState, queue_size=5)
        self.lock = threading.Lock()
        self.coarse: np.ndarray | None = None
        self.last_image_stamp: rospy.Time | None = None
        rospy.Subscriber("/camera/image_topdown", Image, self.on_image, queue_size=1)
        deadline = time.monotonic() + 30
        publishers = (self.coarse_pub, self.predicted_pub)
        while any(p.get_num_connections() == 0 for p in publishers):
            self.assertLess(time.monotonic(), deadline, "refiner_node does not subscribe")
            time.sleep(0.05)

    def on_image(self, msg: Image) -> None:
        """A stand-in for perception: the same coarse state for every frame, with its stamp."""
        with self.lock:
            self.last_image_stamp = msg.header.stamp
            coarse = self.coarse
        if coarse is not None:
            self.coarse_pub.publish(numpy_to_rope_state(coarse, msg.header.stamp))

    def refined_after(self, stamp: rospy.Time) -> tuple[np.ndarray, rospy.Time]:
        """The first refined state of a frame stamped after ``stamp``."""
        deadline = time.monotonic() + 30
        while True:
            msg = self.topics.fresh("refined")
            if msg.header.stamp > stamp:
                return rope_state_to_numpy(msg), msg.header.stamp
            self.assertLess(time.monotonic(), deadline, "no refined state after the stamp")

    def test_prediction_starts_its_window_then_the_coarse_state_again(self):
        x = np.linspace(-0.3, 0.5, 65)
        rope = np.stack([x, 0.12 * np.sin(5 * x)], 1)
        self.assertTrue(
            rospy.ServiceProxy("/sim/reset", ResetRope)(state=numpy_to_rope_state(rope)).success
        )
        truth = rope_state_to_numpy(self.topics.fresh("truth"))
        with self.lock:
            self.coarse = truth + np.array([0.25, 0.0])  # off the rope, out of the loss's reach
        # Without a prediction the coarse state is what the refiner starts from.
        self.topics.fresh("refined")
        stamp = self.topics.fresh("truth").header.stamp
        off, _ = self.refined_after(stamp)
        rospy.loginfo("coarse only: %.4f m from the truth", deviation(off, truth))
        self.assertGreater(deviation(off, truth), 0.1)

        # A prediction 1.5 cm off, stamped now: it starts the next frame, later frames of its
        # window warm-start from the refined state, the coarse state is not used.
        predicted = truth + np.array([0.012, -0.009])
        now = self.topics.fresh("truth").header.stamp
        self.predicted_pub.publish(numpy_to_rope_state(predicted, now))
        in_window = []
        stamp = now
        while True:
            points, stamp = self.refined_after(stamp)
            if (stamp - now).to_sec() > HOLD_S - 0.3:
                break
            in_window.append(deviation(points, truth))
        rospy.loginfo("in the prediction's window: %s m from the truth", np.round(in_window, 4))
        self.assertGreaterEqual(len(in_window), 3, in_window)
        self.assertLess(max(in_window), 0.012, in_window)

        # After the window the coarse state (25 cm off) starts the frames again.
        back, _ = self.refined_after(now + rospy.Duration(HOLD_S + 0.5))
        rospy.loginfo("after the window: %.4f m from the truth", deviation(back, truth))
        self.assertGreater(deviation(back, truth), 0.1)

        bad = numpy_to_rope_state(predicted, now)
        bad.points[3].x = math.nan
        self.errors.wait_for(
            "rope/state_predicted.points[3].x is nan", lambda: self.predicted_pub.publish(bad)
        )
        self.topics.fresh("refined")


if __name__ == "__main__":
    rospy.init_node("check_refiner_tracking")
    rostest.rosrun("rope_estimator_cpp", "refiner_node_tracking", RefinerTrackingTest)
