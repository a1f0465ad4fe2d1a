"""pytest tiers for every suite of the repository (scripts/test runs them all):

- ``unit``: no catkin build, no ROS master, no rosrun: the ROS-free libraries and the repository's
  tooling. A test module opts in with ``pytestmark = pytest.mark.unit`` (a single test with the
  decorator). ``.venv/bin/python -m pytest -m unit tests catkin_ws/src/*/test`` runs them in
  seconds on a machine where only scripts/setup's Python step ran.
- ``cuda``: needs a GPU (scripts/gpu_check runs them); skipped where torch sees none.
- ``integration``: everything else (real nodes, rostest helpers, the tools through rosrun, the
  generated messages); marked so here.

With ``-m unit`` a module that opts in to nothing is not even imported, so that its imports of
the catkin build (rope_msgs, the tools) cannot fail the unit run."""

import pathlib
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parent
# The ROS-free Python packages, importable from their sources when the catkin devel space is not
# on the path (appended: a sourced devel space comes first).
for package in ("rope_common", "rope_learning_py", "rope_bringup"):
    source = str(ROOT / "catkin_ws" / "src" / package / "src")
    if source not in sys.path:
        sys.path.append(source)

UNIT_MARKS = ("pytestmark = pytest.mark.unit", "@pytest.mark.unit")


def pytest_ignore_collect(collection_path, config):
    if config.getoption("markexpr") != "unit":
        return None
    path = pathlib.Path(collection_path)
    if path.is_file() and path.name.startswith("test_") and path.suffix == ".py":
        text = path.read_text()
        if not any(mark in text for mark in UNIT_MARKS):
            return True
    return None


def pytest_collection_modifyitems(items):
    cuda = None
    for item in items:
        if item.get_closest_marker("unit") is None:
            item.add_marker(pytest.mark.integration)
        if item.get_closest_marker("cuda") is not None:
            if cuda is None:
                import torch  # noqa: PLC0415 (only where a suite has CUDA tests)

                cuda = torch.cuda.is_available()
            if not cuda:
                item.add_marker(pytest.mark.skip(reason="needs a CUDA GPU; torch sees none"))
