#!/usr/bin/env python3
"""Count test cases in JUnit XML files: prints 'PASSED FAILED SKIPPED' for scripts/test.

    count_test_results.py FILE_OR_DIR...   (directories are searched for *.xml)

A test case with a <failure> or <error> child counts as failed, one with <skipped> as skipped.
A result file that cannot be parsed counts as one failure, so a crashed test never reads as passed.
rostest writes two files per launch file: rostest-*.xml with one case "test<NAME>" for the launch,
and rosunit-<NAME>.xml with the test node's own cases. The launch's case is counted only when the
test node's file is missing (the node never ran), so each test is counted once.
"""

import pathlib
import sys
import xml.etree.ElementTree as ElementTree


def count(path: pathlib.Path) -> tuple[int, int, int]:
    try:
        root = ElementTree.parse(path).getroot()
    except ElementTree.ParseError as error:
        print(f"unreadable test result {path}: {error}", file=sys.stderr)
        return 0, 1, 0
    passed = failed = skipped = 0
    for case in root.iter("testcase"):
        name = case.get("name", "")
        if path.name.startswith("rostest-") and name.startswith("test"):
            if (path.parent / f"rosunit-{name[len('test'):]}.xml").exists():
                continue
        if case.find("failure") is not None or case.find("error") is not None:
            failed += 1
        elif case.find("skipped") is not None:
            skipped += 1
        else:
            passed += 1
    # A suite-level error with no test cases (a test node that never started) is a failure.
    suite_errors = int(root.get("errors") or 0) + int(root.get("failures") or 0)
    if passed + failed + skipped == 0 and suite_errors:
        failed += 1
    return passed, failed, skipped


def main() -> int:
    totals = [0, 0, 0]
    for arg in sys.argv[1:]:
        path = pathlib.Path(arg)
        files = sorted(path.rglob("*.xml")) if path.is_dir() else [path] if path.exists() else []
        for file in files:
            for i, n in enumerate(count(file)):
                totals[i] += n
    print(*totals)
    return 0


if __name__ == "__main__":
    sys.exit(main())
