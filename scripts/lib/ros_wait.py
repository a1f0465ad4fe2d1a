#!/usr/bin/env python3
"""Wait until the ROS master, a topic (a publisher of it) or a service is registered.

    ros_wait.py master [--timeout S]
    ros_wait.py topic NAME [--timeout S]
    ros_wait.py service NAME [--timeout S]

Exits 0 as soon as it is there, 1 with a message naming what was missing after the timeout.
Used by scripts/lib/stack.sh; polls the master's XML-RPC API, no node is created.
"""

import argparse
import os
import sys
import time

import rosgraph


def present(master: rosgraph.Master, kind: str, name: str) -> bool:
    if kind == "master":
        return rosgraph.is_master_online()
    if not rosgraph.is_master_online():
        return False
    if kind == "topic":
        publishers, _, _ = master.getSystemState()
        return any(topic == name and nodes for topic, nodes in publishers)
    try:
        master.lookupService(name)
        return True
    except rosgraph.MasterError:
        return False


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("kind", choices=("master", "topic", "service"))
    parser.add_argument("name", nargs="?", default="")
    parser.add_argument("--timeout", type=float, default=20.0, help="seconds (default 20)")
    args = parser.parse_args()
    if args.kind != "master" and not args.name.startswith("/"):
        parser.error(f"{args.kind} name '{args.name}' must be a global name starting with '/'")
    master = rosgraph.Master("/ros_wait")
    deadline = time.monotonic() + args.timeout
    while True:
        if present(master, args.kind, args.name):
            return 0
        if time.monotonic() >= deadline:
            uri = os.environ.get("ROS_MASTER_URI", "http://localhost:11311")
            what = "the ROS master" if args.kind == "master" else f"{args.kind} {args.name}"
            print(f"timed out after {args.timeout:g} s waiting for {what} at {uri}",
                  file=sys.stderr)
            return 1
        time.sleep(0.1)


if __name__ == "__main__":
    sys.exit(main())
