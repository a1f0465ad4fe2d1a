#!/usr/bin/env python3
"""rostest node for rectify_node.test."""

import time
import unittest

import numpy as np
import rospy
import rostest
from rosgraph_msgs.msg import Log
from sensor_msgs.msg import Image

from rope_common.conversions import numpy_to_rope_state, rope_state_to_numpy
from rope_common.topdown_camera import TopDownCamera
from rope_msgs.msg import RopeState
from rope_msgs.srv import ResetRope


class RectifyNodeTest(unittest.TestCase):
    def setUp(self) -> None:
        rospy.wait_for_service("/sim/reset", timeout=60)
        self.errors: list[str] = []
        self.latest: dict = {}
        self.subs = [
            rospy.Subscriber("/camera/image_topdown", Image, self.keep("top")),
            rospy.Subscriber("/rope/state_true", RopeState, self.keep("state")),
            rospy.Subscriber("/rosout", Log, self.on_log),
        ]
        self.raw = rospy.Publisher("/camera/image_raw", Image, queue_size=2)

    def keep(self, key):
        def callback(msg) -> None:
            self.latest[key] = msg
        return callback

    def on_log(self, msg: Log) -> None:
        if msg.level >= Log.ERROR and msg.name.endswith("/rectify"):
            self.errors.append(msg.msg)

    def fresh(self, key, timeout_s=60.0):
        self.latest.pop(key, None)
        deadline = time.monotonic() + timeout_s
        while key not in self.latest:
            self.assertLess(time.monotonic(), deadline, f"nothing for {key}")
            time.sleep(0.05)
        return self.latest[key]

    def test_top_down_view_shows_the_rope_where_the_truth_is_and_bad_images_are_dropped(self):
        x = np.linspace(-0.3, 0.5, 65)
        rope = np.stack([x, 0.15 * np.sin(4 * x)], 1)
        reset = rospy.ServiceProxy("/sim/reset", ResetRope)
        self.assertTrue(reset(state=numpy_to_rope_state(rope)).success)
        truth = rope_state_to_numpy(self.fresh("state"))
        top = self.fresh("top")
        self.assertEqual((top.width, top.height, top.encoding, top.header.frame_id),
                         (224, 224, "rgb8", "table"))
        image = np.frombuffer(top.data, np.uint8).reshape(224, 224, 3).astype(int)
        pixels = TopDownCamera(1.0).table_to_pixel(truth)
        red = [image[int(round(v)), int(round(u))] for u, v in pixels[5:60]]
        red = np.array(red)
        # The plain domain's rope is red on white: every sampled point of the truth is red.
        self.assertTrue(((red[:, 0] > 150) & (red[:, 1] < 120)).mean() > 0.9, red[:10])
        # A wrong-size image on camera/image_raw: reported and dropped, the node keeps serving.
        bad = Image(width=320, height=240, encoding="rgb8", step=960, data=bytes(320 * 240 * 3))
        bad.header.frame_id = "camera_optical"
        deadline = time.monotonic() + 20
        while not any("is 320 x 240, camera_info says 640 x 480" in e for e in self.errors):
            self.assertLess(time.monotonic(), deadline, f"no error report; got {self.errors}")
            self.raw.publish(bad)
            time.sleep(0.2)
        self.fresh("top")


if __name__ == "__main__":
    rospy.init_node("check_rectify_node")
    rostest.rosrun("rope_estimator_cpp", "rectify_node", RectifyNodeTest)
