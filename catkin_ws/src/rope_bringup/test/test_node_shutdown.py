"""perception_node stops cleanly on Ctrl-C while frames stream in (a real master, the real node
with the shipped checkpoint, a real publisher)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

from test_stack_helpers import _default_sigint, free_port, start_master

PUBLISHER = """
import numpy as np, rospy
from sensor_msgs.msg import Image
rospy.init_node("frames")
pub = rospy.Publisher("/camera/image_topdown", Image, queue_size=1)
rgb = np.full((224, 224, 3), 255, np.uint8)
rgb[100:124, 20:200] = (200, 30, 30)
rate = rospy.Rate(60)
while not rospy.is_shutdown():
    msg = Image(height=224, width=224, encoding="rgb8", step=224 * 3, data=rgb.tobytes())
    msg.header.stamp = rospy.Time.now()
    pub.publish(msg)
    rate.sleep()
"""


def _start(command: list[str], env: dict[str, str], **kwargs) -> subprocess.Popen:
    return subprocess.Popen(
        command, env=env, start_new_session=True, preexec_fn=_default_sigint, **kwargs
    )


def test_perception_node_exits_cleanly_on_sigint_with_frames_in_flight(tmp_path):
    # Before its torch objects were freed on the main thread, the node aborted here every time
    # (std::terminate, exit status 134): its model was freed on a callback thread while the
    # interpreter shut down.
    port = free_port()
    env = dict(
        os.environ,
        ROS_MASTER_URI=f"http://localhost:{port}",
        ROS_HOME=str(tmp_path / "ros_home"),
        PYTHONUNBUFFERED="1",
    )
    master = start_master(port, tmp_path / "ros_home")
    procs = []
    try:
        log = tmp_path / "perception_node.log"
        with open(log, "w") as out:
            node = _start(
                ["rosrun", "rope_learning_py", "perception_node"],
                env,
                stdout=out,
                stderr=subprocess.STDOUT,
            )
            procs.append(node)
            procs.append(_start([sys.executable, "-c", PUBLISHER], env, stdout=subprocess.DEVNULL))
            deadline = time.monotonic() + 90
            while "100 frames" not in log.read_text():
                assert node.poll() is None, log.read_text()
                assert time.monotonic() < deadline, f"no 100 frames in 90 s:\n{log.read_text()}"
                time.sleep(0.2)
            os.killpg(node.pid, signal.SIGINT)
            status = node.wait(timeout=30)
        text = log.read_text()
        assert status == 0, f"exit status {status}:\n{text[-3000:]}"
        assert "terminate called" not in text, text[-3000:]
    finally:
        for proc in procs:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
        os.killpg(master.pid, signal.SIGINT)
        master.wait(timeout=20)
