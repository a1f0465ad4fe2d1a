"""L(t) of recorded trials: ``scripts/analyze_trials`` reads the bags that ``run_trial`` records and
writes L(t) as CSV and a plot.

    scripts/analyze_trials BAG... [--csv FILE] [--plot FILE] [--json]

L(t) is the average deviation (direction-agnostic mean point distance, metres) from the goal of
the true state (``/rope/state_true``) and of the estimated one (``/rope/state``) at the
observation the planner used before its action t (t = actions executed so far), and after the
last action."""

import argparse
import csv
import json
import math
import sys
from dataclasses import dataclass, field

import numpy as np

from rope_common.conversions import rope_state_to_numpy
from rope_common.metrics import deviation
from rope_common.time_series import nearest_in_time

TOPICS = {
    "/camera/image_topdown": ("sensor_msgs.msg", "Image"),
    "/rope/state": ("rope_msgs.msg", "RopeState"),
    "/rope/state_true": ("rope_msgs.msg", "RopeState"),
    "/rope/state_coarse": ("rope_msgs.msg", "RopeState"),
    "/rope/state_predicted": ("rope_msgs.msg", "RopeState"),
    "/rope/goal": ("rope_msgs.msg", "RopeState"),
    "/mppi/plan": ("rope_msgs.msg", "ActionPlan"),
    "/mppi/status": ("rope_msgs.msg", "PlannerStatus"),
    "/executor/action": ("rope_msgs.msg", "ExecutedAction"),
    "/joint_states": ("sensor_msgs.msg", "JointState"),
}
REACHED, STOPPED = 3, 5
STATE_NAMES = {
    0: "IDLE",
    1: "PLANNING",
    2: "EXECUTING",
    3: "REACHED",
    4: "FAILED",
    5: "STOPPED",
    6: "STALE",
}


class TrialError(RuntimeError):
    """A trial that could not run or a bag that cannot be analysed; the text says why."""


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


def reindex_bag(path: str) -> None:
    """Rebuilds the index of a bag whose recording was killed (what ``rosbag reindex`` does, in
    place; the messages written before the kill are kept)."""
    import rosbag  # noqa: PLC0415

    try:
        with rosbag.Bag(path, "a", allow_unindexed=True) as bag:
            for _ in bag.reindex():
                pass
    except (OSError, rosbag.ROSBagException) as error:
        raise TrialError(f"{path}: cannot be reindexed: {error}") from None


def analyze_bag(path: str, reindex: bool = False) -> TrialCurve:
    """The trial's L(t) from its bag; an unindexed bag (a recording killed with SIGKILL) is a
    TrialError saying so, or with ``reindex`` is reindexed first."""
    import rosbag  # noqa: PLC0415 (ROS Python, imported where it is needed)

    curve = TrialCurve(bag=path)
    try:
        bag = rosbag.Bag(path)
    except rosbag.ROSBagUnindexedException:
        if not reindex:
            raise TrialError(
                f"{path}: the bag is not indexed (its recording was killed before it closed it); "
                f"run `rosbag reindex {path}` or analyze_trials --reindex"
            ) from None
        print(f"analyze_trials: {path}: not indexed; reindexing", file=sys.stderr)
        reindex_bag(path)
        return analyze_bag(path, reindex=False)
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


def analyze_parser() -> argparse.ArgumentParser:
    """analyze_trials's arguments."""
    parser = argparse.ArgumentParser(prog="analyze_trials", description="L(t) of recorded trials")
    parser.add_argument("bags", nargs="+")
    parser.add_argument("--csv", default="trials.csv")
    parser.add_argument("--plot", default="trials.png")
    parser.add_argument("--json", action="store_true", help="print a JSON summary line")
    parser.add_argument(
        "--reindex",
        action="store_true",
        help="reindex a bag whose recording was killed (in place) instead of refusing it",
    )
    return parser


def analyze_main(argv: list[str] | None = None) -> int:
    args = analyze_parser().parse_args(argv)
    try:
        curves = [analyze_bag(b, args.reindex) for b in args.bags]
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


if __name__ == "__main__":
    sys.exit(analyze_main())
