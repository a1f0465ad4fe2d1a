"""Helpers for the stack's tests: the latest message on each topic and a node's error reports on
/rosout (for rostest test nodes), waiting for a condition, and running a package's tool with
rosrun."""

from __future__ import annotations

import subprocess
import threading
import time

import numpy as np
import rospy
from rosgraph_msgs.msg import Log

from rope_common.conversions import rope_state_to_numpy
from rope_common.metrics import deviation


def send_until(condition, send, what: str, timeout_s: float = 20.0, period_s: float = 0.2) -> None:
    """Calls ``send()`` every ``period_s`` until ``condition()`` is true; AssertionError naming
    ``what`` after ``timeout_s`` wall seconds (a rostest on sim time may run far faster or slower
    than the wall clock). For a message that must reach a node's subscriber or come back from its
    publisher: either side may count a connection a moment before the other, so one message sent
    when both count it can still go to no one."""
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout_s:.0f} s waiting for {what}")
        send()
        time.sleep(period_s)


def wait_for(condition, what: str, timeout_s: float) -> None:
    """Returns once ``condition()`` is true; AssertionError naming ``what`` after ``timeout_s``
    wall seconds."""
    send_until(condition, lambda: None, what, timeout_s, period_s=0.1)


class LatestMessages:
    """Subscribes to topics and keeps the newest message of each, under a short key."""

    def __init__(self, topics: dict[str, tuple[str, type]]) -> None:
        self._lock = threading.Lock()
        self._latest: dict[str, object] = {}
        self._subs = [
            rospy.Subscriber(topic, kind, self._keep(key)) for key, (topic, kind) in topics.items()
        ]

    def _keep(self, key: str):
        def callback(msg) -> None:
            with self._lock:
                self._latest[key] = msg

        return callback

    def fresh(self, key: str, timeout_s: float = 60.0):
        """The first message under ``key`` that arrives after this call; AssertionError after
        ``timeout_s`` wall seconds."""
        with self._lock:
            self._latest.pop(key, None)
        deadline = time.monotonic() + timeout_s
        while True:
            with self._lock:
                if key in self._latest:
                    return self._latest[key]
            if time.monotonic() > deadline:
                raise AssertionError(f"nothing for '{key}' within {timeout_s} s")
            time.sleep(0.02)

    def frame_after_reset(
        self,
        rope,
        truth_key: str = "truth",
        image_key: str = "image",
        tolerance_m: float = 0.03,
        timeout_s: float = 60.0,
    ):
        """After a reset of the simulated rope to ``rope`` (65 x 2, metres): the first true state
        within ``tolerance_m`` of it (average point distance, either ordering) and then the first
        image stamped at or after that state. A state published before the reset may still come
        in after it, and sim_node publishes a frame's state before it renders the frame's image,
        so an image from before the reset can come in after a later frame's state."""
        rope = np.asarray(rope, dtype=float)
        deadline = time.monotonic() + timeout_s

        def off(msg) -> float:
            return deviation(rope_state_to_numpy(msg), rope)

        truth = self.fresh(truth_key, timeout_s)
        while off(truth) > tolerance_m:
            if time.monotonic() > deadline:
                raise AssertionError(
                    f"'{truth_key}' is {off(truth):.3f} m from the reset rope after {timeout_s} s"
                )
            truth = self.fresh(truth_key, timeout_s)
        image = self.fresh(image_key, timeout_s)
        while image.header.stamp < truth.header.stamp:
            if time.monotonic() > deadline:
                raise AssertionError(f"no '{image_key}' of a frame after the reset")
            image = self.fresh(image_key, timeout_s)
        return truth, image


class ErrorReports:
    """Collects the ERROR (and worse) lines a node sends to /rosout."""

    def __init__(self, node_name: str) -> None:
        self._node = node_name
        self.lines: list[str] = []
        self._sub = rospy.Subscriber("/rosout", Log, self._on_log)

    def _on_log(self, msg: Log) -> None:
        if msg.level >= Log.ERROR and msg.name.endswith(self._node):
            self.lines.append(msg.msg)

    def wait_for(self, text: str, send, timeout_s: float = 20.0) -> None:
        """Calls ``send()`` every 0.2 s until a report containing ``text`` arrives (the node's
        /rosout connection may come up after the first message)."""
        try:
            send_until(lambda: any(text in line for line in self.lines), send, text, timeout_s)
        except AssertionError:
            raise AssertionError(f"no report containing '{text}'; got {self.lines}") from None


def rosrun(package: str, tool: str, *args, timeout: float = 300) -> subprocess.CompletedProcess:
    """``rosrun package tool args...`` with its output captured as text (arguments as str)."""
    return subprocess.run(
        ["rosrun", package, tool, *map(str, args)], capture_output=True, text=True, timeout=timeout
    )
