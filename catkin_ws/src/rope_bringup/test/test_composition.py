"""start_stack and the closed-loop rostest compose the same stack: the same nodes from the same
packages, and the same config/stack.yaml (the rostest may only add its own overrides)."""

from __future__ import annotations

import pathlib
import re
import xml.etree.ElementTree as ElementTree

import pytest
import yaml

pytestmark = pytest.mark.unit  # no catkin build needed (conftest.py)

PACKAGE = pathlib.Path(__file__).resolve().parents[1]


def start_stack_nodes() -> set[tuple[str, str, str]]:
    text = (PACKAGE / "scripts" / "start_stack").read_text()
    found = re.findall(r"^\s*stack_start_node (\S+) (\S+) (\S+)", text, flags=re.MULTILINE)
    return {(name, package, executable) for name, package, executable in found}


def launch_nodes(path: pathlib.Path) -> tuple[set[tuple[str, str, str]], list[str]]:
    root = ElementTree.parse(path).getroot()
    nodes = {(n.get("name"), n.get("pkg"), n.get("type")) for n in root.iter("node")}
    loaded = [r.get("file") for r in root.iter("rosparam") if r.get("command") == "load"]
    return nodes, loaded


def test_the_closed_loop_rostest_starts_the_nodes_start_stack_starts():
    nodes, _ = launch_nodes(PACKAGE / "test" / "closed_loop.test")
    assert nodes == start_stack_nodes()
    assert len(nodes) == 6


def test_both_read_the_one_stack_yaml():
    _, loaded = launch_nodes(PACKAGE / "test" / "closed_loop.test")
    assert loaded == ["$(find rope_bringup)/config/stack.yaml"]
    assert 'config="$pkg/config/stack.yaml"' in (PACKAGE / "scripts" / "start_stack").read_text()
    config = yaml.safe_load((PACKAGE / "config" / "stack.yaml").read_text())
    # every node section of the YAML belongs to a node the stack starts
    node_names = {name for name, _, _ in start_stack_nodes()}
    sections = {key for key, value in config.items() if isinstance(value, dict)}
    assert sections <= node_names, sections - node_names


def test_the_rostest_sets_no_global_parameter_of_its_own():
    root = ElementTree.parse(PACKAGE / "test" / "closed_loop.test").getroot()
    assert [p.get("name") for p in root.findall("param")] == []
