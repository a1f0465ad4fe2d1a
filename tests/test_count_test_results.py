"""Tests of scripts/lib/count_test_results.py, which makes scripts/test's closing line."""

import pathlib
import subprocess
import sys

import pytest

pytestmark = pytest.mark.unit  # no catkin build needed (conftest.py)

ROOT = pathlib.Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts" / "lib" / "count_test_results.py"


def counts(*paths: pathlib.Path) -> list[int]:
    out = subprocess.run(
        [sys.executable, str(SCRIPT), *map(str, paths)], check=True, capture_output=True, text=True
    ).stdout
    return [int(n) for n in out.split()]


def write(path: pathlib.Path, text: str) -> pathlib.Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def test_counts_passed_failed_errored_and_skipped(tmp_path):
    write(
        tmp_path / "pkg" / "gtest-a.xml",
        """<testsuites><testsuite>
        <testcase name="ok"/><testcase name="bad"><failure message="x"/></testcase>
        <testcase name="crash"><error message="y"/></testcase>
        <testcase name="later"><skipped/></testcase>
        </testsuite></testsuites>""",
    )
    assert counts(tmp_path) == [1, 2, 1]


def test_unreadable_file_and_empty_errored_suite_count_as_failures(tmp_path):
    write(tmp_path / "broken.xml", "<testsuite><testcase")
    write(tmp_path / "MISSING-x.xml", '<testsuite tests="1" errors="1"></testsuite>')
    assert counts(tmp_path) == [0, 2, 0]


def test_rostest_launch_case_counted_only_without_the_node_file(tmp_path):
    wrapper = '<testsuite><testcase name="testrelay"><failure message="f"/></testcase></testsuite>'
    write(tmp_path / "a" / "rostest-tests_relay.xml", wrapper)
    write(tmp_path / "a" / "rosunit-relay.xml", '<testsuite><testcase name="t"/></testsuite>')
    write(tmp_path / "b" / "rostest-tests_relay.xml", wrapper)  # the test node never wrote its file
    assert counts(tmp_path / "a") == [1, 0, 0]
    assert counts(tmp_path / "b") == [0, 1, 0]


def test_missing_paths_count_nothing(tmp_path):
    assert counts(tmp_path / "nope.xml") == [0, 0, 0]
