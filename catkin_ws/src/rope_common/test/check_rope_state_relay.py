#!/usr/bin/env python3
"""rostest node for rope_state_relay.test: what arrives on the relay's outputs, and on /rosout."""

import functools
import math
import threading
import unittest

import numpy as np
import rospy
import rostest
from visualization_msgs.msg import MarkerArray

from rope_common.conversions import numpy_to_rope_state, rope_state_to_numpy
from rope_common.testing import ErrorReports, send_until, wait_for
from rope_msgs.msg import RopeState


def rope(offset_m: float) -> np.ndarray:
    s = np.linspace(0.0, 1.0, 65)
    return np.stack([s - 0.5 + offset_m, 0.1 * np.sin(2 * math.pi * s)], axis=1)


class RopeStateRelayTest(unittest.TestCase):
    def setUp(self) -> None:
        self.lock = threading.Lock()
        self.states: list[RopeState] = []
        self.markers: list[MarkerArray] = []
        self.errors = ErrorReports("/relay")
        self.pub = rospy.Publisher("/rope/state_raw", RopeState, queue_size=10)
        self.subs = [
            rospy.Subscriber("/rope/state", RopeState, self.keep(self.states)),
            rospy.Subscriber("/rope/markers", MarkerArray, self.keep(self.markers)),
        ]
        wait_for(lambda: self.pub.get_num_connections() > 0, "relay subscribes", 10)
        wait_for(lambda: all(s.get_num_connections() > 0 for s in self.subs), "connections", 10)

    def tearDown(self) -> None:
        for sub in self.subs:
            sub.unregister()
        self.pub.unregister()

    def keep(self, sink: list):
        def callback(msg) -> None:
            with self.lock:
                sink.append(msg)

        return callback

    def test_relays_valid_and_drops_malformed(self) -> None:
        # Published until its markers arrive: this side counts a connection once it has the
        # relay's reply, and the relay's publisher may add it a moment later.
        sent = numpy_to_rope_state(rope(0.0), rospy.Time.now())
        send_until(
            lambda: self.markers and self.states, lambda: self.pub.publish(sent), "markers", 10
        )
        np.testing.assert_allclose(rope_state_to_numpy(self.states[-1]), rope_state_to_numpy(sent))
        self.assertEqual(self.markers[-1].markers[0].ns, "estimate")
        self.assertEqual(len(self.markers[-1].markers[0].points), 65)

        short = numpy_to_rope_state(rope(0.01))
        short.points = short.points[:64]
        nan = numpy_to_rope_state(rope(0.02))
        nan.points[30].x = float("nan")
        wrong_frame = numpy_to_rope_state(rope(0.03))
        wrong_frame.header.frame_id = "map"
        expected = (
            (short, "rope_state_in.points has 64 points, expected 65"),
            (nan, "rope_state_in.points[30].x is nan"),
            (wrong_frame, "rope_state_in.header.frame_id is 'map', expected 'table'"),
        )
        for bad, text in expected:
            self.errors.wait_for(text, functools.partial(self.pub.publish, bad), timeout_s=10)

        # Still serving: the next valid state comes through, and none of the bad ones did (the
        # first state may have come through more than once).
        after = numpy_to_rope_state(rope(0.04), rospy.Time.now())
        self.pub.publish(after)
        wait_for(lambda: self.states[-1].points[0].x == after.points[0].x, "the relayed state", 10)
        np.testing.assert_allclose(rope_state_to_numpy(self.states[-1]), rope_state_to_numpy(after))
        good = {msg.points[0].x for msg in (sent, after)}
        with self.lock:
            relayed = [msg.points[0].x for msg in self.states]
        self.assertEqual(relayed.count(after.points[0].x), 1, relayed)
        self.assertTrue(set(relayed) <= good, relayed)


if __name__ == "__main__":
    rospy.init_node("check_rope_state_relay")
    rostest.rosrun("rope_stack_tests", "rope_state_relay", RopeStateRelayTest)
