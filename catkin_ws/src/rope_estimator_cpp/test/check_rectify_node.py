#!/usr/bin/env python3
"""rostest node for rectify_node.test."""

import unittest

import numpy as np
import rospy
import rostest
from sensor_msgs.msg import Image

from rope_common.conversions import numpy_to_rope_state, rope_state_to_numpy
from rope_common.testing import ErrorReports, LatestMessages
from rope_common.topdown_camera import TopDownCamera
from rope_msgs.msg import RopeState
from rope_msgs.srv import ResetRope


class RectifyNodeTest(unittest.TestCase):
    def setUp(self) -> None:
        rospy.wait_for_service("/sim/reset", timeout=60)
        self.topics = LatestMessages(
            {"top": ("/camera/image_topdown", Image), "state": ("/rope/state_true", RopeState)}
        )
        self.errors = ErrorReports("/rectify")
        self.raw = rospy.Publisher("/camera/image_raw", Image, queue_size=2)

    def test_top_down_view_shows_the_rope_where_the_truth_is_and_bad_images_are_dropped(self):
        x = np.linspace(-0.3, 0.5, 65)
        rope = np.stack([x, 0.15 * np.sin(4 * x)], 1)
        reset = rospy.ServiceProxy("/sim/reset", ResetRope)
        self.assertTrue(reset(state=numpy_to_rope_state(rope)).success)
        state = self.topics.fresh("state")
        truth = rope_state_to_numpy(state)
        # A view of the reset rope: images rendered before the reset may still be in the
        # rectifier's queue (the simulator outruns it), so wait for one stamped after the state.
        top = self.topics.fresh("top")
        for _ in range(50):
            if top.header.stamp >= state.header.stamp:
                break
            top = self.topics.fresh("top")
        self.assertGreaterEqual(top.header.stamp, state.header.stamp)
        self.assertEqual(
            (top.width, top.height, top.encoding, top.header.frame_id), (224, 224, "rgb8", "table")
        )
        image = np.frombuffer(top.data, np.uint8).reshape(224, 224, 3).astype(int)
        pixels = TopDownCamera(1.0).table_to_pixel(truth)
        red = [image[int(round(v)), int(round(u))] for u, v in pixels[5:60]]
        red = np.array(red)
        # The plain domain's rope is red on white: every sampled point of the truth is red.
        self.assertTrue(((red[:, 0] > 150) & (red[:, 1] < 120)).mean() > 0.9, red[:10])
        # A wrong-size image on camera/image_raw: reported and dropped, the node keeps serving.
        bad = Image(width=320, height=240, encoding="rgb8", step=960, data=bytes(320 * 240 * 3))
        bad.header.frame_id = "camera_optical"
        self.errors.wait_for(
            "is 320 x 240, camera_info says 640 x 480", lambda: self.raw.publish(bad)
        )
        self.topics.fresh("top")


if __name__ == "__main__":
    rospy.init_node("check_rectify_node")
    rostest.rosrun("rope_estimator_cpp", "rectify_node", RectifyNodeTest)
