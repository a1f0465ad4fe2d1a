#!/usr/bin/env python3
"""Check a stack parameter file before `rosparam load`: every top-level key is a global parameter
the stack reads or a node that it starts, and a node's key holds a dictionary of its private
parameters (each node itself refuses private keys it does not read, at its start).

    stack_config.py FILE --globals workspace_m use_sim_time --nodes sim_node mppi_node ...

Exits 0 when the file passes, 2 with a message naming the file and each offending key.
"""

import argparse
import difflib
import sys

import yaml


def problems(config, globals_: list[str], nodes: list[str]) -> list[str]:
    """What is wrong with the parsed file ``config``, one line per key."""
    if config is None:
        return []
    if not isinstance(config, dict):
        return [f"the file holds {type(config).__name__}, expected a dictionary of parameters"]
    known = [*globals_, *nodes]
    out = []
    for key, value in config.items():
        if key in nodes:
            if not isinstance(value, dict):
                out.append(f"'{key}' is {value!r}, expected a dictionary of its parameters")
        elif key not in globals_:
            close = difflib.get_close_matches(str(key), known, n=1)
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            out.append(
                f"unknown key '{key}'{hint}: expected a global parameter ({', '.join(globals_)}) "
                f"or a node of the stack ({', '.join(nodes)})"
            )
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("file")
    parser.add_argument("--globals", nargs="*", default=[], dest="globals_")
    parser.add_argument("--nodes", nargs="*", default=[])
    args = parser.parse_args()
    try:
        with open(args.file) as f:
            config = yaml.safe_load(f)
    except (OSError, yaml.YAMLError) as error:
        print(f"{args.file}: cannot be read as YAML: {error}", file=sys.stderr)
        return 2
    found = problems(config, args.globals_, args.nodes)
    for line in found:
        print(f"{args.file}: {line}", file=sys.stderr)
    return 2 if found else 0


if __name__ == "__main__":
    sys.exit(main())
