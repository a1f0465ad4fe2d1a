#!/usr/bin/env python3
"""rostest node for refiner_node.test."""

import math
import time
import unittest

import numpy as np
import rospy
import rostest
from rosgraph_msgs.msg import Log
from sensor_msgs.msg import Image

from rope_common.conversions import numpy_to_rope_state, rope_state_to_numpy
from rope_msgs.msg import RopeState
from rope_msgs.srv import ResetRope


class RefinerNodeTest(unittest.TestCase):
    def setUp(self) -> None:
        rospy.wait_for_service("/sim/reset", timeout=60)
        self.latest: dict = {}
        self.errors: list[str] = []
        self.subs = [
            rospy.Subscriber("/camera/image_topdown", Image, self.keep("image")),
            rospy.Subscriber("/rope/state_true", RopeState, self.keep("truth")),
            rospy.Subscriber("/rope/state", RopeState, self.keep("refined")),
            rospy.Subscriber("/rosout", Log, self.on_log),
        ]
        self.coarse = rospy.Publisher("/rope/state_coarse", RopeState, queue_size=5)
        deadline = time.monotonic() + 30
        while self.coarse.get_num_connections() == 0:
            self.assertLess(time.monotonic(), deadline, "refiner_node does not subscribe")
            time.sleep(0.05)

    def keep(self, key):
        def callback(msg) -> None:
            self.latest[key] = msg
        return callback

    def on_log(self, msg: Log) -> None:
        if msg.level >= Log.ERROR and msg.name.endswith("/refiner"):
            self.errors.append(msg.msg)

    def fresh(self, key, timeout_s=60.0):
        self.latest.pop(key, None)
        deadline = time.monotonic() + timeout_s
        while key not in self.latest:
            self.assertLess(time.monotonic(), deadline, f"nothing for {key}")
            time.sleep(0.02)
        return self.latest[key]

    def test_refines_a_coarse_estimate_toward_the_truth_and_drops_a_bad_one(self):
        x = np.linspace(-0.3, 0.5, 65)
        rope = np.stack([x, 0.12 * np.sin(5 * x)], 1)
        self.assertTrue(rospy.ServiceProxy("/sim/reset", ResetRope)(
            state=numpy_to_rope_state(rope)).success)
        truth = rope_state_to_numpy(self.fresh("truth"))
        image = self.fresh("image")
        coarse = truth + np.array([0.012, -0.009])  # 1.5 cm off
        msg = numpy_to_rope_state(coarse, image.header.stamp)
        self.coarse.publish(msg)
        refined = self.fresh("refined")
        self.assertEqual(len(refined.confidence), 65)
        before = np.linalg.norm(coarse - truth, axis=1).mean()
        after = np.linalg.norm(rope_state_to_numpy(refined) - truth, axis=1).mean()
        rospy.loginfo("average deviation from the truth: coarse %.4f m, refined %.4f m", before, after)
        self.assertLess(after, 0.6 * before, (before, after))
        # Warm start: later frames keep being refined without new coarse states.
        self.fresh("refined")
        bad = numpy_to_rope_state(coarse, image.header.stamp)
        bad.points[10].y = math.nan
        deadline = time.monotonic() + 20
        while not any("rope/state_coarse.points[10].y is nan" in e for e in self.errors):
            self.assertLess(time.monotonic(), deadline, f"no error report; got {self.errors}")
            self.coarse.publish(bad)
            time.sleep(0.2)
        self.fresh("refined")


if __name__ == "__main__":
    rospy.init_node("check_refiner_node")
    rostest.rosrun("rope_estimator_cpp", "refiner_node", RefinerNodeTest)
