"""scripts/lib/stack_config.py, start_stack's check of its parameter file (the script as a
program, and its problems() on parsed files)."""

import importlib.util
import pathlib
import subprocess
import sys

import pytest

pytestmark = pytest.mark.unit  # no catkin build needed (conftest.py)

SCRIPT = pathlib.Path(__file__).resolve().parents[1] / "scripts" / "lib" / "stack_config.py"
STACK_YAML = SCRIPT.parents[2] / "config" / "stack.yaml"
NODES = ["sim_node", "rectify_node", "perception_node", "refiner_node", "dynamics_server",
         "mppi_node"]  # fmt: skip
GLOBALS = ["workspace_m", "use_sim_time"]


def load():
    spec = importlib.util.spec_from_file_location("stack_config", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def run(path):
    return subprocess.run(
        [sys.executable, str(SCRIPT), str(path), "--globals", *GLOBALS, "--nodes", *NODES],
        capture_output=True,
        text=True,
        timeout=30,
    )


def test_the_shipped_stack_yaml_passes():
    proc = run(STACK_YAML)
    assert proc.returncode == 0, proc.stderr


def test_an_unknown_key_is_named_with_the_closest_known_one(tmp_path):
    path = tmp_path / "stack.yaml"
    path.write_text("workspace_m: 1.0\nuse_sim_tme: true\nmppi_node: {horizon: 10}\n")
    proc = run(path)
    assert proc.returncode == 2
    assert f"{path}: unknown key 'use_sim_tme' (did you mean 'use_sim_time'?)" in proc.stderr


def test_problems_of_parsed_files():
    problems = load().problems
    assert problems(None, GLOBALS, NODES) == []
    assert problems({"sim_node": {"seed": 1}, "workspace_m": 1.0}, GLOBALS, NODES) == []
    assert problems({"sim_node": 3}, GLOBALS, NODES) == [
        "'sim_node' is 3, expected a dictionary of its parameters"
    ]
    assert problems([1, 2], GLOBALS, NODES) == [
        "the file holds list, expected a dictionary of parameters"
    ]
    (line,) = problems({"planner": {}}, GLOBALS, NODES)
    assert line.startswith("unknown key 'planner'")


def test_a_file_that_is_not_yaml_is_refused(tmp_path):
    path = tmp_path / "stack.yaml"
    path.write_text("sim_node: [unclosed\n")
    proc = run(path)
    assert proc.returncode == 2
    assert "cannot be read as YAML" in proc.stderr
