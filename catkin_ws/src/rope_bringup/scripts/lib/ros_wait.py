#!/usr/bin/env python3
"""Wait until the ROS master, a topic (a publisher of it), a service or a live node is there.

    ros_wait.py master [--timeout S]
    ros_wait.py topic NAME [--timeout S]
    ros_wait.py service NAME [--timeout S]
    ros_wait.py node NAME [--timeout S]

    --while-alive PGID: give up as soon as that process group has no process left (the node that
    should bring it up has exited), instead of waiting out the timeout.

Exits 0 as soon as it is there, 1 with a message naming what was missing after the timeout.
A node counts when the master has it and it answers at its URI (a node killed without
unregistering stays at the master). Used by scripts/lib/stack.sh; polls the XML-RPC APIs, no node
is created.
"""

import argparse
import os
import socket
import sys
import time
import xmlrpc.client

import rosgraph


def present(master: rosgraph.Master, kind: str, name: str) -> bool:
    if kind == "master":
        return rosgraph.is_master_online()
    if not rosgraph.is_master_online():
        return False
    if kind == "node":
        try:
            uri = master.lookupNode(name)
        except rosgraph.MasterError:
            return False
        previous = socket.getdefaulttimeout()
        socket.setdefaulttimeout(1.0)
        try:
            code, _, _ = xmlrpc.client.ServerProxy(uri).getPid("/ros_wait")
            return code == 1
        except (OSError, xmlrpc.client.Error):
            return False
        finally:
            socket.setdefaulttimeout(previous)
    if kind == "topic":
        publishers, _, _ = master.getSystemState()
        return any(topic == name and nodes for topic, nodes in publishers)
    try:
        master.lookupService(name)
        return True
    except rosgraph.MasterError:
        return False


def group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("kind", choices=("master", "topic", "service", "node"))
    parser.add_argument("name", nargs="?", default="")
    parser.add_argument("--timeout", type=float, default=20.0, help="seconds (default 20)")
    parser.add_argument("--while-alive", type=int, metavar="PGID", help="process group to watch")
    args = parser.parse_args()
    if args.kind != "master" and not args.name.startswith("/"):
        parser.error(f"{args.kind} name '{args.name}' must be a global name starting with '/'")
    master = rosgraph.Master("/ros_wait")
    deadline = time.monotonic() + args.timeout
    while True:
        if present(master, args.kind, args.name):
            return 0
        if args.while_alive is not None and not group_alive(args.while_alive):
            what = "the ROS master" if args.kind == "master" else f"{args.kind} {args.name}"
            print(
                f"gave up waiting for {what}: the process that should bring it up "
                f"(group {args.while_alive}) has exited",
                file=sys.stderr,
            )
            return 1
        if time.monotonic() >= deadline:
            uri = os.environ.get("ROS_MASTER_URI", "http://localhost:11311")
            what = "the ROS master" if args.kind == "master" else f"{args.kind} {args.name}"
            print(
                f"timed out after {args.timeout:g} s waiting for {what} at {uri}", file=sys.stderr
            )
            return 1
        time.sleep(0.1)


if __name__ == "__main__":
    sys.exit(main())
