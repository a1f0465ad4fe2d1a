"""The packages' layers, checked from their files: the ground (rope_msgs, rope_common, panda_model,
rope_models) depends on nothing of the stack above it, nothing depends on the bring-up package,
the dependency graph has no cycle, and every Python import, rosrun call, launch-file node and C++
include of another package of the stack is declared in the using package's package.xml (tests may
use test_depend). With no cycle and every use declared, no Python package imports one that
depends on it."""

from __future__ import annotations

import pathlib
import re
import xml.etree.ElementTree as ElementTree

import pytest

pytestmark = pytest.mark.unit  # no catkin build needed (conftest.py)

SRC = pathlib.Path(__file__).resolve().parents[1] / "catkin_ws" / "src"
GROUND = {"rope_msgs", "rope_common", "panda_model", "rope_models"}
TOP = {"rope_bringup", "rope_stack_tests"}
PYTHON_PACKAGES = {  # importable module -> catkin package
    "rope_msgs": "rope_msgs",
    "rope_common": "rope_common",
    "rope_learning": "rope_learning_py",
    "rope_bringup": "rope_bringup",
}
DEPEND_TAGS = ("depend", "build_depend", "build_export_depend", "exec_depend", "run_depend")


def packages() -> dict[str, dict]:
    found = {}
    for manifest in sorted(SRC.glob("*/package.xml")):
        root = ElementTree.parse(manifest).getroot()
        name = root.findtext("name")
        found[name] = {
            "folder": manifest.parent.resolve(),
            "depends": {e.text.strip() for tag in DEPEND_TAGS for e in root.iter(tag)},
            "test_depends": {e.text.strip() for e in root.iter("test_depend")},
        }
    return found


PACKAGES = packages()
STACK = set(PACKAGES)


def stack_depends(name: str, tests: bool = True) -> set[str]:
    info = PACKAGES[name]
    return (info["depends"] | (info["test_depends"] if tests else set())) & STACK


def source_files(folder: pathlib.Path):
    for path in folder.rglob("*"):
        if not path.is_file() or path.suffix in {".png", ".jpg", ".pt", ".json", ".h5", ".md"}:
            continue
        try:
            text = path.read_text()
        except UnicodeDecodeError:
            continue
        yield path, text


IMPORT = re.compile(r"^\s*(?:from|import)\s+(\w+)", re.M)
ROSRUN = re.compile(r"""rosrun["',\s]+(\w+)""")
LAUNCH_PKG = re.compile(r"""\bpkg="(\w+)"|\$\(find (\w+)\)""")
INCLUDE = re.compile(r"""^\s*#include\s+["<](\w+)/""", re.M)


def uses(path: pathlib.Path, text: str) -> set[str]:
    used = set()
    if path.suffix in {".cpp", ".h", ".hpp"}:
        used |= {m for m in INCLUDE.findall(text) if m in STACK}
    else:
        is_python = path.suffix == ".py" or text.startswith("#!/usr/bin/env python")
        if is_python:
            used |= {PYTHON_PACKAGES[m] for m in IMPORT.findall(text) if m in PYTHON_PACKAGES}
        if path.suffix in {".test", ".launch"}:
            used |= {a or b for a, b in LAUNCH_PKG.findall(text)} & STACK
        used |= {m for m in ROSRUN.findall(text) if m in STACK}
    return used


def test_the_stack_is_found():
    assert GROUND | TOP | {"panda_bullet_sim", "rope_estimator_cpp", "rope_learning_py"} <= STACK


@pytest.mark.parametrize("name", sorted(GROUND))
def test_the_ground_depends_only_on_the_ground(name):
    assert stack_depends(name) <= GROUND, stack_depends(name) - GROUND


@pytest.mark.parametrize("name", sorted(STACK))
def test_nothing_depends_on_the_top_floor(name):
    assert not (stack_depends(name) & (TOP - {name})), stack_depends(name) & TOP


def test_the_dependency_graph_has_no_cycle():
    state: dict[str, str] = {}

    def visit(name: str, path: list[str]) -> None:
        if state.get(name) == "done":
            return
        assert state.get(name) != "open", "cycle: " + " -> ".join([*path, name])
        state[name] = "open"
        for dep in sorted(stack_depends(name)):
            visit(dep, [*path, name])
        state[name] = "done"

    for name in sorted(STACK):
        visit(name, [])


@pytest.mark.parametrize("name", sorted(STACK))
def test_every_use_of_another_package_is_declared(name):
    folder = PACKAGES[name]["folder"]
    missing = []
    for path, text in source_files(folder):
        in_tests = "test" in path.relative_to(folder).parts[0]
        declared = stack_depends(name, tests=in_tests) | {name}
        for used in sorted(uses(path, text) - declared):
            missing.append(f"{path.relative_to(folder)} uses {used}")
    assert not missing, f"{name}/package.xml does not declare: " + "; ".join(missing)
