"""Loud parameters: every node of the stack refuses, at its start, a parameter of the wrong type,
out of range or unknown to it, naming the parameter and its value and exiting 1 (a real master,
the real nodes through rosrun); start_stack refuses a parameter file with a key that names no node
or global parameter of the stack."""

from __future__ import annotations

import os
import signal
import subprocess

import pytest
from test_stack_helpers import PACKAGE, ROOT, free_port, start_master

# (package, node, parameter, its value as YAML, what the log must say)
CASES = [
    (
        "panda_bullet_sim",
        "sim_node",
        "publish_rate_hz",
        "fast",
        "~publish_rate_hz is 'fast' (a string), expected a number",
    ),
    (
        "panda_bullet_sim",
        "sim_node",
        "publish_rate_hz",
        "-2",
        "~publish_rate_hz is -2, expected above 0",
    ),
    ("panda_bullet_sim", "sim_node", "domian", "real", "unknown parameter ~domian"),
    (
        "panda_bullet_sim",
        "sim_node",
        "camera_eye_m",
        "[0.1, 0.2]",
        "~camera_eye_m is [0.1, 0.2], expected 3 numbers",
    ),
    (
        "rope_estimator_cpp",
        "rectify_node",
        "size_px",
        "2.5",
        "~size_px is 2.5 (a number), expected an integer",
    ),
    (
        "rope_estimator_cpp",
        "refiner_node",
        "loss",
        "l1",
        "~loss is 'l1', expected one of 'gmm' 'l2'",
    ),
    (
        "rope_estimator_cpp",
        "refiner_node",
        "iterations",
        "0",
        "~iterations is 0, expected at least 1",
    ),
    ("rope_mpc", "mppi_node", "horizon", "true", "~horizon is true (a bool), expected an integer"),
    ("rope_mpc", "mppi_node", "sample_per_node", "3", "unknown parameter ~sample_per_node"),
    (
        "rope_common",
        "rope_state_relay",
        "publish_markers",
        "1",
        "~publish_markers is 1 (an integer), expected a bool",
    ),
    (
        "rope_learning_py",
        "perception_node",
        "symmetries",
        "4",
        "~symmetries is 4, expected one of [1, 8]",
    ),
    ("rope_learning_py", "dynamics_server", "thread", "1", "unknown parameter ~thread"),
]


@pytest.fixture(scope="module")
def master(tmp_path_factory):
    port = free_port()
    proc = start_master(port, tmp_path_factory.mktemp("ros_home"))
    yield port
    os.killpg(proc.pid, signal.SIGINT)
    proc.wait(timeout=20)


@pytest.mark.parametrize(("package", "node", "key", "value", "message"), CASES)
def test_a_node_refuses_a_bad_parameter_at_its_start(
    master, tmp_path, package, node, key, value, message
):
    name = f"loud_{node}_{key}"
    env = dict(os.environ, ROS_MASTER_URI=f"http://localhost:{master}", ROS_HOME=str(tmp_path))
    # rosparam reads the value as YAML: 'fast' a string, -2 an integer, [0.1, 0.2] a list.
    subprocess.run(["rosparam", "set", f"/{name}/{key}", value], env=env, check=True, timeout=30)
    try:
        proc = subprocess.run(
            ["rosrun", package, node, f"__name:={name}"],
            capture_output=True,
            text=True,
            env=env,
            timeout=60,
        )
    finally:
        subprocess.run(["rosparam", "delete", f"/{name}"], env=env, timeout=30)
    output = proc.stdout + proc.stderr
    assert proc.returncode == 1, output
    assert message in output, output


def start_stack(config, run_dir) -> subprocess.CompletedProcess:
    command = ["bash", str(PACKAGE / "scripts" / "start_stack"), "--config", str(config)]
    command += ["--run-dir", str(run_dir)]
    return subprocess.run(command, capture_output=True, text=True, timeout=60, cwd=ROOT)


def test_start_stack_refuses_an_unknown_key_naming_it(tmp_path):
    config = tmp_path / "stack.yaml"
    text = (PACKAGE / "config" / "stack.yaml").read_text()
    config.write_text(text.replace("mppi_node:", "mpi_node:"))
    proc = start_stack(config, tmp_path / "run")
    assert proc.returncode == 2, proc.stderr
    assert "unknown key 'mpi_node' (did you mean 'mppi_node'?)" in proc.stderr
    assert not (tmp_path / "run").exists()  # refused before anything started


def test_start_stack_refuses_a_node_key_that_is_not_a_dictionary(tmp_path):
    config = tmp_path / "stack.yaml"
    config.write_text("workspace_m: 1.0\nsim_node: 4.0\n")
    proc = start_stack(config, tmp_path / "run")
    assert proc.returncode == 2, proc.stderr
    assert "'sim_node' is 4.0, expected a dictionary of its parameters" in proc.stderr
