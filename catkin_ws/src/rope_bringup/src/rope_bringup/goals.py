"""Goal states for the closed loop: from a JSON file, from a seed (the rope sim_node lays for it)
or from a goal image (perception and refinement), and ``scripts/set_goal``, which latches one on
``/rope/goal``.

    scripts/set_goal (--state FILE | --seed S | --image FILE) [--checkpoint C]
                     [--refine | --no-refine] [--symmetries 1|8] [--save OUT.json] [--duration S]

A goal image goes through the perception network only, by default as the median of its answers
over the image's 8 symmetries; --refine adds the image-loss refinement. Measured on 100 plain
test renders (seed 2001), mean deviation from the true rope: 2.7 cm (8 symmetries), 3.2 cm (one
pass), 4.4 cm with the refinement after either: the refinement fits the rope's outline better
(outline distance, median 9.4 -> 3.9 mm) but slides the points along it, and the planner's cost
compares points (results/perception, "Test-time symmetries"). For photos of another rope use
the finetuned checkpoint with --refine.

A state file is JSON with ``points_m``: 65 [x, y] pairs in metres, frame ``table`` (what
``estimate_image`` and ``rope_state_for_seed`` write). The goal stays latched while the command
runs (Ctrl-C, or --duration S wall-clock seconds, ends it; with --duration 0 it publishes and
exits, and the goal reaches only those already subscribed)."""

import argparse
import json
import pathlib
import subprocess
import sys
import tempfile
import time

import numpy as np
import rosgraph
import rospy

from rope_common.conversions import numpy_to_rope_state
from rope_common.node_params import shipped_model
from rope_msgs.msg import RopeState

NUM_POINTS = 65


class GoalError(ValueError):
    """A goal that cannot be made; the text names the source and the value."""


def points_from_json(text: str, source: str) -> np.ndarray:
    try:
        payload = json.loads(text)
    except json.JSONDecodeError as error:
        raise GoalError(f"{source} is not JSON: {error}") from None
    if not isinstance(payload, dict) or "points_m" not in payload:
        raise GoalError(f"{source} has no 'points_m' (65 [x, y] pairs in metres)")
    try:
        points = np.asarray(payload["points_m"], dtype=np.float64)
    except (TypeError, ValueError):
        raise GoalError(f"{source} 'points_m' is not a list of numbers") from None
    if points.shape != (NUM_POINTS, 2):
        raise GoalError(f"{source} 'points_m' has shape {points.shape}, expected (65, 2)")
    if not np.isfinite(points).all():
        raise GoalError(f"{source} 'points_m' has non-finite values")
    return points


def goal_from_state_file(path: str) -> np.ndarray:
    try:
        text = pathlib.Path(path).read_text()
    except OSError as error:
        raise GoalError(f"--state {path}: {error.strerror}") from None
    return points_from_json(text, f"--state {path}")


def _run(command: list[str], what: str) -> str:
    run = subprocess.run(command, capture_output=True, text=True)
    if run.returncode != 0:
        raise GoalError(f"{what} failed ({run.returncode}): {run.stderr.strip()}")
    return run.stdout


def goal_from_seed(seed: int) -> np.ndarray:
    """The settled random b-spline rope that /sim/reset lays for ``seed``."""
    if not 0 <= seed <= 0xFFFFFFFF:
        raise GoalError(f"--seed is {seed}, expected 0 .. 4294967295")
    out = _run(
        ["rosrun", "panda_bullet_sim", "rope_state_for_seed", "--seed", str(seed)],
        f"rope_state_for_seed --seed {seed}",
    )
    return points_from_json(out, f"rope_state_for_seed --seed {seed}")


def goal_near_seed(seed: int, near_seed: int, radius_m: float) -> np.ndarray:
    """The settled b-spline rope near the one of ``near_seed``: its control points each moved by
    up to ``radius_m``, drawn from ``seed`` (rope_state_for_seed --near-seed)."""
    for name, value in (("seed", seed), ("near seed", near_seed)):
        if not 0 <= value <= 0xFFFFFFFF:
            raise GoalError(f"{name} is {value}, expected 0 .. 4294967295")
    if not 0.0 <= radius_m <= 1.0:
        raise GoalError(f"radius is {radius_m} m, expected 0 .. 1")
    command = ["rosrun", "panda_bullet_sim", "rope_state_for_seed", "--seed", str(seed)]
    command += ["--near-seed", str(near_seed), "--radius-m", repr(radius_m)]
    what = f"rope_state_for_seed --seed {seed} --near-seed {near_seed} --radius-m {radius_m}"
    return points_from_json(_run(command, what), what)


def all_reachable(points: np.ndarray) -> bool:
    """Whether the arm can grasp at every point (rope_mpc's reachable_points, the planners'
    test, for the simulator's base pose)."""
    text = "".join(f"{x:.6f} {y:.6f}\n" for x, y in np.asarray(points, np.float64))
    run = subprocess.run(
        ["rosrun", "rope_mpc", "reachable_points"], input=text, capture_output=True, text=True
    )
    if run.returncode != 0:
        raise GoalError(f"reachable_points failed ({run.returncode}): {run.stderr.strip()}")
    return run.stdout.strip().splitlines()[-1] == "all 1"


def goal_from_image(
    image: str, checkpoint: str, refine: bool, workspace_m: float, symmetries: int = 8
) -> np.ndarray:
    """Perception (and the image-loss refinement) on a goal image of any size; ``symmetries`` 8
    takes the network's median answer over the image's 8 symmetries (estimate_image)."""
    if not pathlib.Path(image).is_file():
        raise GoalError(f"--image {image} is not a file")
    with tempfile.TemporaryDirectory() as tmp:
        out = pathlib.Path(tmp, "estimate")
        command = ["rosrun", "rope_learning_py", "estimate_image", "--model", checkpoint]
        command += ["--image", image, "--out", str(out), "--workspace-m", str(workspace_m)]
        command += ["--symmetries", str(symmetries)]
        if refine:
            command.append("--refine")
        _run(command, f"estimate_image on {image}")
        text = (out / "state.json").read_text()
        return points_from_json(text, f"estimate_image on {image}")


def default_checkpoint() -> str:
    """The shipped perception_cpu.pt (package rope_models)."""
    try:
        return shipped_model("perception_cpu.pt")
    except FileNotFoundError as error:
        raise GoalError(f"{error}; or give --checkpoint") from None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="set_goal", description=__doc__.split("\n\n")[0])
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--state", help="JSON file with points_m")
    source.add_argument("--seed", type=int, help="the rope /sim/reset lays for this seed")
    source.add_argument("--image", help="a goal image (any size; perception + refinement)")
    parser.add_argument("--checkpoint", default=None, help="perception checkpoint for --image")
    refine = parser.add_mutually_exclusive_group()
    refine.add_argument(
        "--refine", dest="refine", action="store_true", help="--image: add the image loss"
    )
    refine.add_argument(
        "--no-refine", dest="refine", action="store_false", help="--image: network only (default)"
    )
    parser.set_defaults(refine=False)
    parser.add_argument(
        "--symmetries",
        type=int,
        choices=[1, 8],
        default=8,
        help="--image: the network's median over the image's 8 symmetries (8, default) or 1 pass",
    )
    parser.add_argument("--save", help="also write the goal as JSON (points_m)")
    parser.add_argument("--duration", type=float, default=-1.0, help="seconds (-1: until Ctrl-C)")
    args = parser.parse_args(argv)
    try:
        if args.state:
            points = goal_from_state_file(args.state)
        elif args.seed is not None:
            points = goal_from_seed(args.seed)
        else:
            workspace_m = (
                float(rospy.get_param("/workspace_m", 1.0)) if rosgraph.is_master_online() else 1.0
            )
            points = goal_from_image(
                args.image,
                args.checkpoint or default_checkpoint(),
                args.refine,
                workspace_m,
                args.symmetries,
            )
    except GoalError as error:
        print(f"set_goal: {error}", file=sys.stderr)
        return 1
    if args.save:
        pathlib.Path(args.save).write_text(json.dumps({"points_m": points.tolist()}) + "\n")
    if not rosgraph.is_master_online():
        print(
            "set_goal: no ROS master answers at $ROS_MASTER_URI; start the stack first",
            file=sys.stderr,
        )
        return 1
    rospy.init_node("set_goal", anonymous=True, disable_signals=False)
    pub = rospy.Publisher("rope/goal", RopeState, queue_size=1, latch=True)
    pub.publish(numpy_to_rope_state(points, rospy.Time.now()))
    print(f"set_goal: goal latched on {pub.resolved_name} (Ctrl-C to stop)", file=sys.stderr)
    if args.duration == 0:
        rospy.sleep(0.5)
        return 0
    # Wall seconds: on sim time the simulator's clock may run many times faster.
    deadline = None if args.duration < 0 else time.monotonic() + args.duration
    while not rospy.is_shutdown() and (deadline is None or time.monotonic() < deadline):
        time.sleep(0.2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
