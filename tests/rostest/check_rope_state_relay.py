#!/usr/bin/env python3
"""rostest node for rope_state_relay.test: what arrives on the relay's outputs, and on /rosout."""

import math
import threading
import time
import unittest

import numpy as np
import rospy
import rostest
from rosgraph_msgs.msg import Log
from visualization_msgs.msg import MarkerArray

from rope_common.conversions import numpy_to_rope_state, rope_state_to_numpy
from rope_msgs.msg import RopeState


def rope(offset_m: float) -> np.ndarray:
    s = np.linspace(0.0, 1.0, 65)
    return np.stack([s - 0.5 + offset_m, 0.1 * np.sin(2 * math.pi * s)], axis=1)


class RopeStateRelayTest(unittest.TestCase):
    def setUp(self) -> None:
        self.lock = threading.Lock()
        self.states: list[RopeState] = []
        self.markers: list[MarkerArray] = []
        self.errors: list[str] = []
        self.pub = rospy.Publisher("/rope/state_raw", RopeState, queue_size=10)
        self.subs = [
            rospy.Subscriber("/rope/state", RopeState, self.keep(self.states)),
            rospy.Subscriber("/rope/markers", MarkerArray, self.keep(self.markers)),
            rospy.Subscriber("/rosout", Log, self.on_log),
        ]
        self.wait_for(lambda: self.pub.get_num_connections() > 0, "relay subscribes")
        self.wait_for(lambda: all(s.get_num_connections() > 0 for s in self.subs), "connections")

    def tearDown(self) -> None:
        for sub in self.subs:
            sub.unregister()
        self.pub.unregister()

    def keep(self, sink: list):
        def callback(msg) -> None:
            with self.lock:
                sink.append(msg)

        return callback

    def on_log(self, msg: Log) -> None:
        if msg.level >= Log.ERROR and msg.name.endswith("/relay"):
            with self.lock:
                self.errors.append(msg.msg)

    def wait_for(self, condition, what: str, timeout_s: float = 10.0) -> None:
        deadline = time.monotonic() + timeout_s
        while not condition():
            if time.monotonic() > deadline:
                self.fail(f"timed out after {timeout_s} s waiting for {what}")
            time.sleep(0.05)

    def publish_valid(self, offset_m: float) -> RopeState:
        msg = numpy_to_rope_state(rope(offset_m), rospy.Time.now())
        count = len(self.states)
        self.pub.publish(msg)
        self.wait_for(lambda: len(self.states) > count, "the relayed state")
        return msg

    def test_relays_valid_and_drops_malformed(self) -> None:
        # Published until its markers arrive: this side counts a connection once it has the
        # relay's reply, and the relay's publisher may add it a moment later, so the first
        # state's markers can go to no one.
        sent = numpy_to_rope_state(rope(0.0), rospy.Time.now())
        deadline = time.monotonic() + 10.0
        while not (self.markers and self.states):
            self.assertLess(time.monotonic(), deadline, "timed out waiting for the markers")
            self.pub.publish(sent)
            time.sleep(0.2)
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
            # Published until its report arrives: the relay's /rosout connection may come up late.
            deadline = time.monotonic() + 10.0
            while not any(text in e for e in self.errors):
                self.assertLess(time.monotonic(), deadline, f"no report containing '{text}'")
                self.pub.publish(bad)
                time.sleep(0.2)

        # Still serving: the next valid state comes through, and none of the bad ones did (the
        # first state may have come through more than once).
        after = self.publish_valid(0.04)
        np.testing.assert_allclose(rope_state_to_numpy(self.states[-1]), rope_state_to_numpy(after))
        good = {msg.points[0].x for msg in (sent, after)}
        with self.lock:
            relayed = [msg.points[0].x for msg in self.states]
        self.assertEqual(relayed.count(after.points[0].x), 1, relayed)
        self.assertTrue(set(relayed) <= good, relayed)


if __name__ == "__main__":
    rospy.init_node("check_rope_state_relay")
    rostest.rosrun("rope_stack_tests", "rope_state_relay", RopeStateRelayTest)
