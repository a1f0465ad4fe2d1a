"""Runs panda_bullet_sim's ``replay_motion`` on a motion file: the deviations of the simulator
from the recording under given rope parameters, several parameter sets at a time."""

from __future__ import annotations

import functools
import json
import pathlib
import subprocess
from concurrent.futures import ThreadPoolExecutor

import yaml

TOOL = "replay_motion"


class ReplayError(RuntimeError):
    """replay_motion failed; the text has its message."""


@functools.cache
def replay_tool() -> str:
    """The path of the built replay_motion (what rosrun would run), looked up once."""
    from catkin.find_in_workspaces import find_in_workspaces  # noqa: PLC0415

    found = find_in_workspaces(
        search_dirs=["libexec"], project="panda_bullet_sim", path=TOOL, first_match_only=True
    )
    if not found:
        raise ReplayError(
            f"panda_bullet_sim's {TOOL} is not built: run catkin_make (scripts/setup), then "
            "source scripts/env.sh"
        )
    return found[0]


def overrides(values: dict[str, float]) -> list[str]:
    args = []
    for key, value in values.items():
        args += ["--set", f"{key}={value!r}"]
    return args


def check_params(params_file: str | pathlib.Path, values: dict[str, float]) -> dict:
    """Every rope parameter the simulator takes from ``params_file`` with ``values`` on top (its
    defaults for keys the file leaves out); ValueError with the simulator's own message (naming
    the key and the value) when it refuses them."""
    run = subprocess.run(
        [replay_tool(), "--check", "--params", str(params_file), *overrides(values)],
        capture_output=True,
        text=True,
        check=False,
    )
    if run.returncode != 0:
        raise ValueError(run.stderr.strip().removeprefix(f"{TOOL}: ") or f"{TOOL} failed")
    return yaml.safe_load(run.stdout)


def cost_of(result: dict) -> float:
    """What identification minimises: the one-step plus the horizon deviation, metres."""
    horizon = result.get("horizon_m")
    return float(result["one_step_m"]) + (float(horizon) if horizon is not None else 0.0)


def replay(
    motion_file: str | pathlib.Path,
    params_file: str | pathlib.Path,
    values: dict[str, float],
    horizon: int,
) -> dict:
    """replay_motion's JSON result for ``values`` on top of ``params_file``, with its cost."""
    command = [
        replay_tool(),
        "--motion",
        str(motion_file),
        "--params",
        str(params_file),
        "--horizon",
        str(horizon),
        "--json",
        *overrides(values),
    ]
    run = subprocess.run(command, capture_output=True, text=True, check=False)
    if run.returncode != 0:
        raise ReplayError(f"{TOOL} {' '.join(overrides(values))}: {run.stderr.strip()}")
    result = json.loads(run.stdout)
    result["cost"] = cost_of(result)
    return result


def replay_many(
    motion_file: str | pathlib.Path,
    params_file: str | pathlib.Path,
    candidates: list[dict[str, float]],
    horizon: int,
    jobs: int,
    progress=None,
) -> list[dict]:
    """replay() for every candidate, ``jobs`` simulator processes at a time, in order;
    ``progress`` (a tqdm bar) is advanced as each finishes."""
    replay_tool()  # fail at once, not in every thread

    def one(values: dict[str, float]) -> dict:
        result = replay(motion_file, params_file, values, horizon)
        if progress is not None:
            progress.update(1)
        return result

    with ThreadPoolExecutor(max_workers=jobs) as pool:
        return list(pool.map(one, candidates))
