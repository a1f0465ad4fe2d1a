"""rope_bringup's scripts/lib/stack.sh with a real master and a real node (rope_state_relay)."""

from __future__ import annotations

import os
import pathlib
import signal
import socket
import subprocess
import time

import pytest
import rosgraph

PACKAGE = pathlib.Path(__file__).resolve().parents[1]  # rope_bringup
ROOT = PACKAGE.parents[2]  # the repository, with scripts/env.sh


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("localhost", 0))
        return s.getsockname()[1]


def _default_sigint() -> None:
    # A shell started with SIGINT ignored cannot trap it, and a command started with & from a
    # non-interactive shell (nohup ... &, as a CI runner may start this suite) inherits it
    # ignored: give the script the default disposition a terminal would.
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def start_script(body: str, run_dir: pathlib.Path, port: int) -> subprocess.Popen:
    script = f"""
set -u
source "{ROOT}/scripts/env.sh"
export ROS_MASTER_URI=http://localhost:{port}
source "{PACKAGE}/scripts/lib/stack.sh"
stack_init "{run_dir}"
{body}
"""
    env = dict(os.environ, ROS_HOME=str(run_dir / "ros_home"))
    return subprocess.Popen(
        ["bash", "-c", script],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=env,
        start_new_session=True,  # its own process group, as a terminal's Ctrl-C would see it
        preexec_fn=_default_sigint,
    )


def read_until(proc: subprocess.Popen, marker: str, timeout_s: float) -> str:
    seen = []
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            break
        seen.append(line)
        if marker in line:
            return "".join(seen)
    proc.kill()
    pytest.fail(f"no '{marker}' within {timeout_s} s; output:\n{''.join(seen)}")


def finish(proc: subprocess.Popen, run_dir: pathlib.Path, timeout_s: float) -> str:
    """The script's output once it exits; on a timeout, fail with its output and the node logs."""
    try:
        output, _ = proc.communicate(timeout=timeout_s)
        return output
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        output, _ = proc.communicate()
        logs = "".join(
            f"--- {log.name}\n{log.read_text()[-2000:]}\n"
            for log in sorted((run_dir / "logs").glob("*.log"))
        )
        pytest.fail(f"the script did not exit within {timeout_s} s; output:\n{output}\n{logs}")


def recorded_pids(run_dir: pathlib.Path) -> dict[str, int]:
    rows = (line.split() for line in (run_dir / "pids").read_text().splitlines())
    return {name: int(pid) for pid, name in rows}


def alive(pid: int) -> bool:
    try:
        os.killpg(pid, 0)
        return True
    except ProcessLookupError:
        return False


def master_online(port: int) -> bool:
    return rosgraph.is_master_online(f"http://localhost:{port}")


def test_master_node_waits_and_ctrl_c_stops_everything(tmp_path):
    port = free_port()
    proc = start_script(
        """
stack_start_master 20
stack_start_node relay rope_common rope_state_relay rope_state_out:=/rope/state
stack_wait_topic /rope/state 20
echo READY
stack_idle
""",
        tmp_path,
        port,
    )
    read_until(proc, "READY", 60)
    pids = recorded_pids(tmp_path)
    assert set(pids) == {"roscore", "relay"}
    assert all(alive(pid) for pid in pids.values())
    assert master_online(port)

    os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C
    # Stopping escalates SIGINT -> SIGTERM -> SIGKILL with 5 s per step and process: allow for all.
    output = finish(proc, tmp_path, 60)
    assert proc.returncode == 130, output
    assert "stopped relay" in output and "stopped roscore" in output
    assert output.index("stopped relay") < output.index("stopped roscore")
    assert not any(alive(pid) for pid in pids.values())
    assert not master_online(port)


def test_wait_times_out_with_a_clear_message_and_cleans_up(tmp_path):
    port = free_port()
    proc = start_script(
        """
stack_start_master 20
stack_wait_service /no/such/service 1 || exit 3
""",
        tmp_path,
        port,
    )
    output, _ = proc.communicate(timeout=60)
    assert proc.returncode == 3, output
    assert "timed out after 1 s waiting for service /no/such/service" in output
    assert "stopped roscore" in output
    assert not master_online(port)


def start_master(port: int, ros_home: pathlib.Path) -> subprocess.Popen:
    """A roscore on ``port`` in a process group of its own, once it answers (stop it with
    SIGINT to its group)."""
    master = subprocess.Popen(
        ["roscore", "-p", str(port)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env=dict(os.environ, ROS_HOME=str(ros_home)),
        start_new_session=True,
        preexec_fn=_default_sigint,
    )
    deadline = time.monotonic() + 20
    while not master_online(port):
        if time.monotonic() > deadline:
            os.killpg(master.pid, signal.SIGKILL)
            pytest.fail("roscore did not come up within 20 s")
        time.sleep(0.1)
    return master


def test_uses_a_running_master_and_leaves_it_running(tmp_path):
    port = free_port()
    master = start_master(port, tmp_path / "ros_home")
    try:
        proc = start_script("stack_start_master 20\n", tmp_path, port)
        output, _ = proc.communicate(timeout=30)
        assert proc.returncode == 0, output
        assert "using the running master" in output
        assert master_online(port)
    finally:
        os.killpg(master.pid, signal.SIGINT)
        master.wait(timeout=20)


def test_a_node_that_exits_is_reported_by_idle(tmp_path):
    port = free_port()
    proc = start_script(
        """
stack_start_master 20
stack_start_node relay rope_common rope_state_relay _marker_width_m:=-1
stack_idle
echo "idle returned $?"
""",
        tmp_path,
        port,
    )
    output, _ = proc.communicate(timeout=60)
    assert "relay exited; see" in output, output
    assert "idle returned 1" in output
    log = (tmp_path / "logs" / "relay.log").read_text()
    assert "~marker_width_m is -1.0, expected above 0.0" in log, log
    assert not master_online(port)


def test_a_second_node_of_a_running_name_is_refused_and_the_first_keeps_running(tmp_path):
    port = free_port()
    first = start_script(
        """
stack_start_master 20
stack_start_node relay rope_common rope_state_relay rope_state_out:=/rope/state
stack_wait_topic /rope/state 20
echo READY
stack_idle
""",
        tmp_path / "first",
        port,
    )
    read_until(first, "READY", 60)
    relay = recorded_pids(tmp_path / "first")["relay"]
    second = start_script(
        """
stack_start_master 20
stack_start_node relay rope_common rope_state_relay || exit 4
echo STARTED
""",
        tmp_path / "second",
        port,
    )
    output = finish(second, tmp_path / "second", 60)
    assert second.returncode == 4, output
    assert "a node /relay is already running" in output and "STARTED" not in output
    assert alive(relay)
    os.killpg(first.pid, signal.SIGINT)
    finish(first, tmp_path / "first", 60)
    assert not alive(relay)


def test_a_wait_gives_up_as_soon_as_the_node_it_waits_for_exits(tmp_path):
    port = free_port()
    began = time.monotonic()
    proc = start_script(
        """
stack_start_master 20
stack_start_node relay rope_common rope_state_relay _marker_widht_m:=0.01
stack_wait_topic /rope_state_out 60
echo "wait returned $?"
""",
        tmp_path,
        port,
    )
    output, _ = proc.communicate(timeout=90)
    assert "wait returned 1" in output, output
    assert time.monotonic() - began < 40, output  # not the 60 s timeout
    assert "relay exited" in output
    assert "unknown parameter ~marker_widht_m" in output  # the end of its log, shown
