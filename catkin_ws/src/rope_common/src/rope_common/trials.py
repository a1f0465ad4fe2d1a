"""Closed-loop trials: ``scripts/run_trial`` runs one on a running stack and records it with
rosbag; ``scripts/analyze_trials`` reads such bags and writes L(t) as CSV and a plot.

    scripts/run_trial (--start-seed S | --start-state FILE) (--goal-seed G | --goal-state FILE)
                      --steps N --bag FILE
                      [--policy mppi|random_shooting|greedy] [--goal-tolerance-m M]
                      [--image-period S] [--timeout S]
                      [--quiet]
    scripts/analyze_trials BAG... [--csv FILE] [--plot FILE] [--json]

A trial resets the simulator to the rope of seed S (or to the state in FILE, JSON with
``points_m`` like a goal file), latches the goal on ``/rope/goal`` with
``/mppi_node/max_steps`` set to N (and ``/mppi_node/goal_tolerance_m`` to M when given), and
records until mppi_node reports REACHED or STOPPED (or the wall-clock timeout, or Ctrl-C); it
then clears the goal and closes the bag, however it ended.
L(t) is the average deviation (direction-agnostic mean point distance, metres) from the goal of
the true state (``/rope/state_true``) and of the estimated one (``/rope/state``) at the
observation the planner used before its action t (t = actions executed so far), and after the
last action."""

import argparse
import csv
import json
import math
import pathlib
import sys
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from rope_common.conversions import rope_state_to_numpy

TOPICS = {
    "/camera/image_topdown": ("sensor_msgs.msg", "Image"),
    "/rope/state": ("rope_msgs.msg", "RopeState"),
    "/rope/state_true": ("rope_msgs.msg", "RopeState"),
    "/rope/state_coarse": ("rope_msgs.msg", "RopeState"),
    "/rope/state_predicted": ("rope_msgs.msg", "RopeState"),
    "/rope/goal": ("rope_msgs.msg", "RopeState"),
    "/mppi/plan": ("rope_msgs.msg", "ActionPlan"),
    "/mppi/status": ("rope_msgs.msg", "PlannerStatus"),
    "/joint_states": ("sensor_msgs.msg", "JointState"),
}
REACHED, STOPPED = 3, 5
STATE_NAMES = {0: "IDLE", 1: "PLANNING", 2: "EXECUTING", 3: "REACHED", 4: "FAILED", 5: "STOPPED"}


class TrialError(RuntimeError):
    """A trial that could not run or a bag that cannot be analysed; the text says why."""


def deviation(state: np.ndarray, goal: np.ndarray) -> float:
    """Average deviation, the smaller over the two orderings of the goal (a rope has no
    preferred end)."""
    forward = np.linalg.norm(state - goal, axis=1).mean()
    backward = np.linalg.norm(state - goal[::-1], axis=1).mean()
    return float(min(forward, backward))


# --------------------------------------------------------------------------------------------
# Analysis


@dataclass
class TrialCurve:
    bag: str
    steps: list[int] = field(default_factory=list)
    true_m: list[float] = field(default_factory=list)
    estimated_m: list[float] = field(default_factory=list)
    # The estimate's own error at each step: its average deviation from the true state.
    estimate_error_m: list[float] = field(default_factory=list)
    planning_s: list[float] = field(default_factory=list)
    outcome: str = "unfinished"

    def at(self, t: int) -> float:
        """L(t) of the true state; after the trial's last step, its final value."""
        if not self.steps:
            return math.nan
        index = int(np.searchsorted(self.steps, t, side="right")) - 1
        return self.true_m[max(index, 0)]


def nearest_in_time(series: list[tuple[float, np.ndarray]], t: float) -> np.ndarray | None:
    """The value of the (stamp, value) pair whose stamp is nearest ``t``; None when empty."""
    if not series:
        return None
    stamps = np.array([s for s, _ in series])
    return series[int(np.argmin(np.abs(stamps - t)))][1]


def analyze_bag(path: str) -> TrialCurve:
    import rosbag  # noqa: PLC0415 (ROS Python, imported where it is needed)

    curve = TrialCurve(bag=path)
    try:
        bag = rosbag.Bag(path)
    except (OSError, rosbag.ROSBagException) as error:
        raise TrialError(f"{path}: cannot be read as a rosbag: {error}") from None
    true_states: list[tuple[float, np.ndarray]] = []
    estimates: list[tuple[float, np.ndarray]] = []
    goal = None
    events = []  # (time, kind, payload) for plans and final statuses
    with bag:
        for topic, msg, received in bag.read_messages(
            topics=["/rope/state_true", "/rope/state", "/rope/goal", "/mppi/plan", "/mppi/status"]
        ):
            if topic == "/rope/goal":
                if msg.points:
                    goal = rope_state_to_numpy(msg)
            elif topic == "/rope/state_true":
                true_states.append((msg.header.stamp.to_sec(), rope_state_to_numpy(msg)))
            elif topic == "/rope/state":
                estimates.append((msg.header.stamp.to_sec(), rope_state_to_numpy(msg)))
            elif topic == "/mppi/plan":
                events.append((received.to_sec(), "plan", msg))
            elif topic == "/mppi/status":
                events.append((received.to_sec(), "status", msg))
    if goal is None:
        raise TrialError(f"{path}: no goal on /rope/goal")
    if not true_states:
        raise TrialError(f"{path}: no /rope/state_true messages")
    step = 0
    by_step: dict[int, tuple[float, float, float]] = {}
    planning_by_step: dict[int, float] = {}
    planned_step = None

    def record(t: float, s: int) -> None:
        true = nearest_in_time(true_states, t)
        est = nearest_in_time(estimates, t)
        if est is None:
            by_step[s] = (deviation(true, goal), math.nan, math.nan)
        else:
            by_step[s] = (deviation(true, goal), deviation(est, goal), deviation(est, true))

    # In the order they were recorded: a plan comes after the PLANNING status of its step (its
    # stamp is the observation it planned from), and the next status carries its planning time.
    for _, kind, msg in sorted(events, key=lambda e: e[0]):
        if kind == "status":
            step = int(msg.step)
            if planned_step is not None and msg.state != 1:
                planning_by_step[planned_step] = float(msg.planning_time_s)
                planned_step = None
            if msg.state in (REACHED, STOPPED):
                record(msg.header.stamp.to_sec(), step)
                curve.outcome = STATE_NAMES[msg.state]
        else:
            record(msg.header.stamp.to_sec(), step)
            planned_step = step
    for s in sorted(by_step):
        curve.steps.append(s)
        curve.true_m.append(by_step[s][0])
        curve.estimated_m.append(by_step[s][1])
        curve.estimate_error_m.append(by_step[s][2])
        curve.planning_s.append(planning_by_step.get(s, math.nan))
    if not curve.steps:
        raise TrialError(f"{path}: no plan was recorded")
    return curve


def write_csv(curves: list[TrialCurve], path: str) -> None:
    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(
            [
                "bag",
                "step",
                "L_true_m",
                "L_estimated_m",
                "estimate_error_m",
                "planning_time_s",
                "outcome",
            ]
        )
        for c in curves:
            errors = c.estimate_error_m or [math.nan] * len(c.steps)  # older records lack them
            rows = zip(c.steps, c.true_m, c.estimated_m, errors, c.planning_s, strict=False)
            for s, lt, le, ee, p in rows:
                writer.writerow(
                    [c.bag, s, f"{lt:.6f}", f"{le:.6f}", f"{ee:.6f}", f"{p:.3f}", c.outcome]
                )


def plot_curves(groups: dict[str, list[TrialCurve]], path: str, horizon: int | None = None) -> None:
    """Mean and spread (one standard deviation) of L(t) over trials, per group (paper Fig. 7)."""
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    for label, curves in groups.items():
        last = horizon if horizon is not None else max(c.steps[-1] for c in curves)
        t = np.arange(last + 1)
        values = np.array([[c.at(k) for k in t] for c in curves])
        mean, std = values.mean(axis=0), values.std(axis=0)
        ax.plot(t, mean * 100, label=f"{label} ({len(curves)} trials)")
        ax.fill_between(t, (mean - std) * 100, (mean + std) * 100, alpha=0.2)
    ax.axhline(2.0, color="grey", linestyle=":", linewidth=1)
    ax.set_xlabel("step t (actions executed)")
    ax.set_ylabel("L(t): average deviation from the goal [cm]")
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def summary(curves: list[TrialCurve]) -> dict:
    def median(values):
        values = [v for v in values if not math.isnan(v)]
        return float(np.median(values)) if values else math.nan

    def mean(values):
        values = [v for v in values if not math.isnan(v)]
        return float(np.mean(values)) if values else math.nan

    return {
        "trials": len(curves),
        "mean_L0_m": mean([c.at(0) for c in curves]),
        "mean_L_final_m": mean([c.true_m[-1] for c in curves]),
        "mean_L60_m": mean([c.at(60) for c in curves]),
        "share_L60_below_2cm": mean([float(c.at(60) < 0.02) for c in curves]),
        "mean_planning_time_s": mean([p for c in curves for p in c.planning_s]),
        # per trial the median over its steps, then the mean over trials
        "mean_median_estimate_error_m": mean(
            [median(c.estimate_error_m) for c in curves if c.estimate_error_m]
        ),
        "outcomes": {o: sum(c.outcome == o for c in curves) for o in {c.outcome for c in curves}},
    }


def analyze_main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="analyze_trials", description="L(t) of recorded trials")
    parser.add_argument("bags", nargs="+")
    parser.add_argument("--csv", default="trials.csv")
    parser.add_argument("--plot", default="trials.png")
    parser.add_argument("--json", action="store_true", help="print a JSON summary line")
    args = parser.parse_args(argv)
    try:
        curves = [analyze_bag(b) for b in args.bags]
    except TrialError as error:
        print(f"analyze_trials: {error}", file=sys.stderr)
        return 1
    write_csv(curves, args.csv)
    plot_curves({"trials": curves}, args.plot)
    for c in curves:
        print(
            f"{c.bag}: L(0) {c.true_m[0] * 100:.1f} cm -> L({c.steps[-1]}) "
            f"{c.true_m[-1] * 100:.1f} cm ({c.outcome})",
            file=sys.stderr,
        )
    print(f"analyze_trials: wrote {args.csv} and {args.plot}", file=sys.stderr)
    if args.json:
        print(json.dumps(summary(curves)))
    return 0


# --------------------------------------------------------------------------------------------
# Recording


class TrialRecorder:
    """Subscribes the trial's topics and writes them into one bag (images every image_period_s
    of ROS time, the rest as they come); close() is safe to call more than once."""

    def __init__(self, path: str, image_period_s: float):
        import importlib  # noqa: PLC0415

        import rosbag  # noqa: PLC0415
        import rospy  # noqa: PLC0415

        self.bag = rosbag.Bag(path, "w")
        self.lock = threading.Lock()
        self.closed = False
        self.image_period = rospy.Duration(image_period_s)
        self.last_image = None
        self.subscribers = []
        for topic, (module, name) in TOPICS.items():
            cls = getattr(importlib.import_module(module), name)
            self.subscribers.append(
                rospy.Subscriber(topic, cls, self._write, callback_args=topic, queue_size=20)
            )

    def _write(self, msg, topic: str) -> None:
        import rospy  # noqa: PLC0415

        now = rospy.Time.now()
        if topic == "/camera/image_topdown":
            if self.last_image is not None and now - self.last_image < self.image_period:
                return
            self.last_image = now
        with self.lock:
            if not self.closed:
                self.bag.write(topic, msg, now if now.to_sec() > 0 else None)

    def close(self) -> None:
        for s in self.subscribers:
            s.unregister()
        with self.lock:
            if not self.closed:
                self.closed = True
                self.bag.close()


def run_main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="run_trial", description="one recorded closed-loop trial")
    start = parser.add_mutually_exclusive_group(required=True)
    start.add_argument("--start-seed", type=int)
    start.add_argument("--start-state", help="JSON file with points_m")
    goal = parser.add_mutually_exclusive_group(required=True)
    goal.add_argument("--goal-seed", type=int)
    goal.add_argument("--goal-state", help="JSON file with points_m")
    parser.add_argument("--steps", type=int, required=True, help="action budget")
    parser.add_argument("--bag", required=True)
    parser.add_argument("--image-period", type=float, default=1.0, help="ROS seconds per image")
    parser.add_argument("--timeout", type=float, default=1800.0, help="wall seconds")
    parser.add_argument(
        "--policy",
        choices=["mppi", "random_shooting", "greedy"],
        help="set /mppi_node/policy for this trial (default: leave it)",
    )
    parser.add_argument(
        "--goal-tolerance-m",
        type=float,
        help="set /mppi_node/goal_tolerance_m for this trial: done when the estimate is closer",
    )
    parser.add_argument("--quiet", action="store_true")
    args = parser.parse_args(argv)
    if args.steps < 0:
        print(f"run_trial: --steps is {args.steps}, expected >= 0", file=sys.stderr)
        return 2
    if args.goal_tolerance_m is not None and not args.goal_tolerance_m >= 0:
        print(
            f"run_trial: --goal-tolerance-m is {args.goal_tolerance_m}, expected >= 0",
            file=sys.stderr,
        )
        return 2

    import rosgraph  # noqa: PLC0415
    import rospy  # noqa: PLC0415

    from rope_common import goals  # noqa: PLC0415
    from rope_common.conversions import numpy_to_rope_state  # noqa: PLC0415
    from rope_msgs.msg import PlannerStatus, RopeState  # noqa: PLC0415
    from rope_msgs.srv import ResetRope  # noqa: PLC0415

    try:
        start_points = (
            goals.points_from_json(
                pathlib.Path(args.start_state).read_text(), f"--start-state {args.start_state}"
            )
            if args.start_state
            else None
        )
        if args.goal_state:
            goal_points = goals.goal_from_state_file(args.goal_state)
        else:
            goal_points = goals.goal_from_seed(args.goal_seed)
    except goals.GoalError as error:
        print(f"run_trial: {error}", file=sys.stderr)
        return 1
    except OSError as error:
        print(f"run_trial: --start-state {args.start_state}: {error.strerror}", file=sys.stderr)
        return 1
    if not rosgraph.is_master_online():
        print(
            "run_trial: no ROS master answers; start the stack (scripts/start_stack)",
            file=sys.stderr,
        )
        return 1
    rospy.init_node("run_trial", anonymous=True)
    half_workspace = 0.5 * float(rospy.get_param("/workspace_m", 1.0))
    goal_name = args.goal_state or f"--goal-seed {args.goal_seed}"
    for name, points in ((goal_name, goal_points), (args.start_state, start_points)):
        if points is not None and float(np.abs(points).max()) > half_workspace:
            print(
                f"run_trial: {name} reaches {float(np.abs(points).max()):.3f} m from the table "
                f"centre, outside the workspace (half side {half_workspace:.3f} m, /workspace_m)",
                file=sys.stderr,
            )
            return 1
    try:
        rospy.wait_for_service("/sim/reset", timeout=30)
        reset_rope = rospy.ServiceProxy("/sim/reset", ResetRope)
        if start_points is not None:
            reset = reset_rope(state=numpy_to_rope_state(start_points))
        else:
            reset = reset_rope(seed=args.start_seed)
    except (rospy.ROSException, rospy.ServiceException) as error:
        print(f"run_trial: /sim/reset failed: {error}", file=sys.stderr)
        return 1
    if not reset.success:
        print(f"run_trial: /sim/reset refused: {reset.message}", file=sys.stderr)
        return 1
    pathlib.Path(args.bag).parent.mkdir(parents=True, exist_ok=True)
    recorder = TrialRecorder(args.bag, args.image_period)
    finished = threading.Event()
    outcome = {"state": None, "rejected": None}
    started = {"stamp": None}
    latest_true = {"points": None}

    def on_true(msg) -> None:
        latest_true["points"] = rope_state_to_numpy(msg)

    def on_status(msg) -> None:
        if started["stamp"] is None or msg.header.stamp < started["stamp"]:
            return
        if (
            msg.state == PlannerStatus.PLANNING
            and not args.quiet
            and latest_true["points"] is not None
        ):
            l_true = deviation(latest_true["points"], goal_points)
            print(
                f"run_trial: step {msg.step:3d}  L_true {l_true * 100:6.2f} cm  "
                f"L_estimated {msg.average_deviation_m * 100:6.2f} cm  "
                f"(last plan {msg.planning_time_s:.2f} s)",
                file=sys.stderr,
                flush=True,
            )
        elif msg.state == PlannerStatus.FAILED and not args.quiet:
            print(
                f"run_trial: step {msg.step:3d}  FAILED: {msg.message}", file=sys.stderr, flush=True
            )
        if msg.state in (PlannerStatus.REACHED, PlannerStatus.STOPPED):
            outcome["state"] = STATE_NAMES[msg.state]
            finished.set()
        elif msg.state == PlannerStatus.FAILED and msg.message.startswith("goal rejected"):
            outcome["rejected"] = msg.message  # the planner will not run this trial
            finished.set()

    goal_pub = rospy.Publisher("/rope/goal", RopeState, queue_size=1, latch=True)
    subs = [
        rospy.Subscriber("/mppi/status", PlannerStatus, on_status, queue_size=50),
        rospy.Subscriber("/rope/state_true", RopeState, on_true, queue_size=5),
    ]
    wall_start = time.monotonic()
    try:
        rospy.set_param("/mppi_node/max_steps", args.steps)
        if args.policy:
            rospy.set_param("/mppi_node/policy", args.policy)
        if args.goal_tolerance_m is not None:
            rospy.set_param("/mppi_node/goal_tolerance_m", args.goal_tolerance_m)
        # Let the estimators see the reset rope before the planner takes its first observation.
        rospy.sleep(1.0)
        started["stamp"] = rospy.Time.now()
        goal_pub.publish(numpy_to_rope_state(goal_points, started["stamp"]))
        print(
            f"run_trial: start {args.start_state or f'seed {args.start_seed}'}, goal "
            f"{args.goal_state or f'seed {args.goal_seed}'}, {args.steps} steps, bag {args.bag}",
            file=sys.stderr,
        )
        while not finished.is_set() and not rospy.is_shutdown():
            if time.monotonic() - wall_start > args.timeout:
                print(f"run_trial: timed out after {args.timeout:.0f} s", file=sys.stderr)
                break
            finished.wait(0.2)
    except KeyboardInterrupt:
        print("run_trial: interrupted", file=sys.stderr)
    finally:
        empty = RopeState()
        empty.header.frame_id = "table"
        goal_pub.publish(empty)  # no goal: the planner stops
        time.sleep(0.5)  # let the latched message reach mppi_node before this node goes
        for s in subs:
            s.unregister()
        recorder.close()
    if outcome["rejected"]:
        print(f"run_trial: mppi_node refused the goal: {outcome['rejected']}", file=sys.stderr)
    print(
        f"run_trial: {outcome['state'] or 'unfinished'} after "
        f"{time.monotonic() - wall_start:.0f} s; bag {args.bag}",
        file=sys.stderr,
    )
    return 0 if outcome["state"] else 1


if __name__ == "__main__":
    commands = {"run": run_main, "analyze": analyze_main}
    if len(sys.argv) < 2 or sys.argv[1] not in commands:
        print("usage: python -m rope_common.trials (run | analyze) ARGS...", file=sys.stderr)
        sys.exit(2)
    sys.exit(commands[sys.argv[1]](sys.argv[2:]))
