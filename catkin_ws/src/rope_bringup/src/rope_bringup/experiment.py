"""The manipulation experiment (paper Sec. IV-D): N random start/goal pairs of ropes of the
rope's length, each method on the same pairs and the same step budget, one recorded trial each;
then L(t) per method as CSV, plot and a table.

    scripts/experiment_manipulation [--pairs N] [--steps T] [--methods mppi,random_shooting,greedy]
                                    [--layout clear|bspline] [--first-seed S] [--goal-radius-m R]
                                    [--goal-tolerance-m M] [--out DIR]
                                    [--pairs-from A] [--pairs-to B]
    python -m rope_bringup.experiment report --out DIR      (tables and plots from what is there)
    python -m rope_bringup.experiment merge --out DIR PART_DIR...   (parts' records, one report)

Independent jobs: ``--pairs-from A --pairs-to B`` runs only the pairs A .. B-1 (default: all of
``--pairs``). A pair's seeds depend on its index alone, so the parts of a split experiment (on
other machines, or side by side with their own ROS_MASTER_URI) hold the trials one run would
have; ``merge`` copies their pairs/ and trials/ records into DIR (refusing two different records
of the same trial or pair) and writes the report of all of them.

Pairs, for each pair i seeds s tried in turn from S + 1000 i:

- ``--layout clear`` (the default): the start is ``layouts.clear_rope`` of seed s, a smooth rope
  that neither crosses nor touches itself (every two points 10 cm or more apart along it at least
  3 cm apart), laid by ``/sim/reset`` as a state; the goal ``layouts.clear_rope_near`` the start
  (``--goal-radius-m`` scales how far), just as clear of itself.
- ``--layout bspline``: the start is the rope sim_node lays for seed s (a b-spline through 6
  random control points), its goal a b-spline near it: the start's control points each moved by
  up to ``--goal-radius-m``, drawn from seed s + 500000. Such ropes mostly cross or touch
  themselves, which no top-down estimate can untangle (results/planning).

Each trial runs until the planner's estimate is within ``--goal-tolerance-m`` of the goal
(default 1 cm, half the 2 cm that L(60) is judged by: the estimate is 1-3 cm off the rope, and a
trial that stopped once the estimate said 2 cm ended 2.4-2.9 cm from the goal in truth) or the
step budget is spent.

Both: ``--goal-radius-m`` defaults to 0.3 m (goals about 11-12 cm from the start in average
deviation); a pair is kept only when both ropes lie at least 5 cm inside the workspace's edge and
the arm can reach every point of both (rope_mpc's reachable_points). Independent random ropes in the
1 m workspace lie 30-60 cm apart, farther than 60 actions of at most 3 cm can carry a whole rope,
and a third of the workspace is out of the arm's reach. The chosen pair is written to
DIR/pairs/pairNNN.json (seeds, both states, L(0)) and reused. A trial whose bag is in DIR/bags with
its ``.done`` marker is skipped, so an interrupted experiment resumes where it stopped. Each
finished trial's L(t) is also kept in DIR/trials/METHOD_pairNNN.json (with the commit it ran at,
from its marker), a few kilobytes, so a folder without its bags (they hold the images and are large)
still reports and resumes: copy pairs/ and trials/ to carry an experiment to another machine (a
trial with a record counts as done). ``report`` writes DIR/results.json, DIR/results.md (a table per
method and one per trial), DIR/l_of_t.csv and
DIR/l_of_t.png from those records."""

import argparse
import dataclasses
import json
import math
import pathlib
import subprocess
import sys
import time

import numpy as np

from rope_bringup import goals, layouts, trial_analysis, trial_runner
from rope_common.metrics import deviation

METHODS = ("mppi", "random_shooting", "greedy")
LABELS = {
    "mppi": "MPPI (ours)",
    "random_shooting": "random shooting",
    "greedy": "greedy",
}


def bag_path(out: pathlib.Path, method: str, pair: int) -> pathlib.Path:
    return out / "bags" / f"{method}_pair{pair:03d}.bag"


def curve_path(out: pathlib.Path, method: str, pair: int) -> pathlib.Path:
    return out / "trials" / f"{method}_pair{pair:03d}.json"


def _commit() -> str:
    try:
        found = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"],
            cwd=pathlib.Path(__file__).resolve().parent,
            capture_output=True,
            text=True,
            check=False,
        )
    except OSError:
        return "unknown"
    return found.stdout.strip() or "unknown"


def finished_pairs(out: pathlib.Path, method: str) -> list[int]:
    """The pairs whose trial with ``method`` finished: a ``.done`` marker or a record."""
    names = [p.stem for p in (out / "bags").glob(f"{method}_pair*.done")]
    names += [p.stem for p in (out / "trials").glob(f"{method}_pair*.json")]
    return sorted({int(name.rsplit("_pair", 1)[1]) for name in names})


def trial_curve(out: pathlib.Path, method: str, pair: int) -> trial_analysis.TrialCurve:
    """A finished trial's L(t): from its record in DIR/trials, else from its bag (and then
    recorded, so that the bag is no longer needed)."""
    record = curve_path(out, method, pair)
    if record.exists():
        try:
            return trial_analysis.TrialCurve(**json.loads(record.read_text())["curve"])
        except (ValueError, KeyError, TypeError) as error:
            raise trial_analysis.TrialError(f"{record}: not a trial record: {error}") from None
    bag = bag_path(out, method, pair)
    if not bag.exists():
        raise trial_analysis.TrialError(f"{bag}: marked done, but neither it nor {record} is there")
    curve = trial_analysis.analyze_bag(str(bag))
    curve.bag = str(bag.relative_to(out)) if bag.is_relative_to(out) else str(bag)
    try:  # the commit the trial ran at, as its marker has it (None: not recorded)
        commit = json.loads(bag.with_suffix(".done").read_text()).get("commit")
    except (OSError, ValueError, AttributeError):
        commit = None
    record.parent.mkdir(parents=True, exist_ok=True)
    record.write_text(json.dumps({"commit": commit, "curve": dataclasses.asdict(curve)}) + "\n")
    return curve


GOAL_SEED_OFFSET = 500000
PAIR_TRIES = 200
LAYOUTS = ("clear", "bspline")
MIN_STRAND_GAP_M = 0.03  # clear layouts: two points >= MIN_STRAND_ARC_M apart along the rope
MIN_STRAND_ARC_M = 0.1
ROPE_LENGTH_M = 1.0  # panda_bullet_sim config/rope.yaml length_m
# Starts and goals keep this far inside the 1 m workspace (the top-down image's edge, and
# mppi_node refuses a goal beyond it).
WORKSPACE_HALF_M = 0.5
EDGE_MARGIN_M = 0.05


def pair_path(out: pathlib.Path, pair: int) -> pathlib.Path:
    return out / "pairs" / f"pair{pair:03d}.json"


def start_state_path(out: pathlib.Path, pair: int) -> pathlib.Path:
    return out / "pairs" / f"pair{pair:03d}_start.json"


def _clear_pair(seed: int, radius_m: float) -> tuple[np.ndarray, np.ndarray] | None:
    """Seed's clear start and goal, or None when either touches itself."""
    rng = np.random.default_rng(seed)
    start, shape = layouts.clear_rope(rng, ROPE_LENGTH_M)
    goal = layouts.clear_rope_near(rng, shape, radius_m)
    gaps = [layouts.strand_gap_m(p, MIN_STRAND_ARC_M) for p in (start, goal)]
    return (start, goal) if min(gaps) >= MIN_STRAND_GAP_M else None


def choose_pair(
    out: pathlib.Path, pair: int, first_seed: int, radius_m: float, layout: str = "clear"
) -> dict:
    """Pair ``pair``'s seeds and states: read back when chosen before (with the same radius and
    layout), else the first seed from first_seed + 1000 pair whose start and goal lie at least
    EDGE_MARGIN_M inside the workspace and are reachable (and, for the clear layout, clear of
    themselves)."""
    if layout not in LAYOUTS:
        raise goals.GoalError(f"--layout is {layout!r}, expected one of {LAYOUTS}")
    path = pair_path(out, pair)
    if path.exists():
        chosen = json.loads(path.read_text())
        if chosen.get("radius_m") != radius_m:
            raise goals.GoalError(
                f"{path} was chosen with --goal-radius-m {chosen.get('radius_m')}, not "
                f"{radius_m}; use another --out or that radius"
            )
        if chosen.get("layout", "bspline") != layout:
            raise goals.GoalError(
                f"{path} was chosen with --layout {chosen.get('layout', 'bspline')}, not "
                f"{layout}; use another --out or that layout"
            )
        return chosen
    for k in range(PAIR_TRIES):
        start_seed = first_seed + 1000 * pair + k
        goal_seed = start_seed + GOAL_SEED_OFFSET
        if layout == "clear":
            found = _clear_pair(start_seed, radius_m)
            if found is None:
                continue
            start, goal = found
        else:
            start = goals.goal_from_seed(start_seed)
            goal = goals.goal_near_seed(goal_seed, start_seed, radius_m)
        both = np.concatenate([start, goal])
        inside = float(np.abs(both).max()) <= WORKSPACE_HALF_M - EDGE_MARGIN_M
        if inside and goals.all_reachable(both):
            chosen = {
                "pair": pair,
                "layout": layout,
                "start_seed": start_seed,
                "goal_seed": goal_seed if layout == "bspline" else start_seed,
                "radius_m": radius_m,
                "L0_m": deviation(start, goal),
                "rejected_unreachable": k,
                "start_points_m": start.tolist(),
                "points_m": goal.tolist(),  # the goal (run_trial --goal-state reads points_m)
            }
            path.parent.mkdir(parents=True, exist_ok=True)
            if layout == "clear":
                start_state_path(out, pair).write_text(
                    json.dumps({"points_m": start.tolist()}) + "\n"
                )
            path.write_text(json.dumps(chosen) + "\n")
            return chosen
    raise goals.GoalError(
        f"pair {pair}: no start seed from {first_seed + 1000 * pair} on gave a reachable pair "
        f"in {PAIR_TRIES} tries"
    )


def pair_range(args: argparse.Namespace) -> range:
    """The pairs this job runs: ``--pairs-from`` .. ``--pairs-to`` (default 0 .. ``--pairs``)."""
    last = args.pairs if args.pairs_to is None else args.pairs_to
    return range(args.pairs_from, last)


def merge(out: pathlib.Path, parts: list[pathlib.Path]) -> dict:
    """Copies the pairs/ and trials/ records of every folder in ``parts`` into ``out`` and
    reports them all. A file that two folders (or ``out`` and a part) hold with different
    contents is refused, naming both: the parts of one experiment never disagree on a pair."""
    copied = 0
    for part in parts:
        if not (part / "pairs").is_dir():
            raise ValueError(f"merge: {part} has no pairs/ folder: not an experiment folder")
        for sub in ("pairs", "trials"):
            for source in sorted((part / sub).glob("*.json")):
                target = out / sub / source.name
                text = source.read_text()
                if target.exists():
                    if target.read_text() != text:
                        raise ValueError(
                            f"merge: {source} and {target} differ: parts of different experiments?"
                        )
                    continue
                target.parent.mkdir(parents=True, exist_ok=True)
                target.write_text(text)
                copied += 1
    print(f"experiment: merged {copied} record(s) from {len(parts)} folder(s)", file=sys.stderr)
    return report(out)


def run_all(args: argparse.Namespace) -> int:
    out = pathlib.Path(args.out)
    (out / "bags").mkdir(parents=True, exist_ok=True)
    methods = [m for m in args.methods.split(",") if m]
    unknown = [m for m in methods if m not in METHODS]
    if unknown:
        print(f"experiment: --methods has {unknown}, expected some of {METHODS}", file=sys.stderr)
        return 2
    finished = {m: set(finished_pairs(out, m)) for m in methods}
    pairs = pair_range(args)
    todo = [(pair, method) for pair in pairs for method in methods if pair not in finished[method]]
    done = len(pairs) * len(methods) - len(todo)
    print(f"experiment: {done} trials recorded already, {len(todo)} to run", file=sys.stderr)
    started = time.monotonic()
    commit = _commit()
    stop = trial_runner.SignalForwarder()  # a Ctrl-C between two trials stops before the next
    for n, (pair, method) in enumerate(todo):
        if stop.signal is not None:
            print(f"experiment: stopped by signal {stop.signal} between trials", file=sys.stderr)
            report(out)
            return 128 + stop.signal
        bag = bag_path(out, method, pair)
        try:
            chosen = choose_pair(out, pair, args.first_seed, args.goal_radius_m, args.layout)
        except goals.GoalError as error:
            print(f"experiment: {error}", file=sys.stderr)
            return 1
        start_seed, goal_seed = chosen["start_seed"], chosen["goal_seed"]
        elapsed = time.monotonic() - started
        eta = "" if n == 0 else f", about {elapsed / n * (len(todo) - n) / 60:.0f} min left"
        print(
            f"experiment: trial {done + n + 1}/{len(pairs) * len(methods)}: pair {pair} "
            f"({method}){eta}",
            file=sys.stderr,
            flush=True,
        )
        command = [sys.executable, "-m", "rope_bringup.trial_runner"]
        if chosen.get("layout", "bspline") == "clear":
            command += ["--start-state", str(start_state_path(out, pair))]
        else:
            command += ["--start-seed", str(start_seed)]
        command += ["--goal-state", str(pair_path(out, pair))]
        command += ["--steps", str(args.steps), "--bag", str(bag), "--policy", method, "--quiet"]
        command += ["--timeout", str(args.trial_timeout)]
        command += ["--goal-tolerance-m", str(args.goal_tolerance_m)]
        returncode = stop.run(subprocess.Popen(command))
        if stop.signal is not None:
            print(
                f"experiment: stopped by signal {stop.signal} during pair {pair} ({method}); "
                "it runs again next time",
                file=sys.stderr,
            )
            report(out)
            return 128 + stop.signal
        if returncode == 0:
            marker = {"start_seed": start_seed, "goal_seed": goal_seed, "commit": commit}
            bag.with_suffix(".done").write_text(json.dumps(marker) + "\n")
        else:
            print(
                f"experiment: pair {pair} ({method}) did not finish; it runs again next time",
                file=sys.stderr,
            )
        report(out)
    return 0


def report(out: pathlib.Path) -> dict:
    groups: dict[str, list[trial_analysis.TrialCurve]] = {}
    for method in METHODS:
        curves = []
        for pair in finished_pairs(out, method):
            try:
                curves.append(trial_curve(out, method, pair))
            except trial_analysis.TrialError as error:
                print(f"experiment: skipped {method}_pair{pair:03d}: {error}", file=sys.stderr)
        if curves:
            groups[method] = curves
    if not groups:
        return {}
    results = {m: trial_analysis.summary(c) for m, c in groups.items()}
    (out / "results.json").write_text(json.dumps(results, indent=2) + "\n")
    trial_analysis.write_csv([c for cs in groups.values() for c in cs], str(out / "l_of_t.csv"))
    steps = max(c.steps[-1] for cs in groups.values() for c in cs)
    trial_analysis.plot_curves(
        {LABELS[m]: c for m, c in groups.items()}, str(out / "l_of_t.png"), steps
    )
    lines = [
        "| method | trials | mean L(0) [cm] | mean L(60) [cm] | L(60) / L(0) | L(60) < 2 cm "
        "| mean final L [cm] | estimate error [cm] | planning step [s] |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for m, r in results.items():
        ratio = r["mean_L60_m"] / r["mean_L0_m"] if r["mean_L0_m"] > 0 else math.nan
        lines.append(
            f"| {LABELS[m]} | {r['trials']} | {r['mean_L0_m'] * 100:.2f} | "
            f"{r['mean_L60_m'] * 100:.2f} | {ratio:.2f} | {r['share_L60_below_2cm'] * 100:.0f} % | "
            f"{r['mean_L_final_m'] * 100:.2f} | {r['mean_median_estimate_error_m'] * 100:.2f} | "
            f"{r['mean_planning_time_s']:.2f} |"
        )
    lines += [
        "",
        "| trial | L(0) | L(20) | L(60) | L(100) [cm] | actions | outcome | estimate error [cm] |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for curves in groups.values():
        for c in curves:
            name = pathlib.Path(c.bag).stem
            errors = [e for e in c.estimate_error_m if not math.isnan(e)]
            error = f"{np.median(errors) * 100:.2f}" if errors else "-"
            at = " | ".join(f"{c.at(t) * 100:.2f}" for t in (0, 20, 60, 100))
            lines.append(f"| {name} | {at} | {c.steps[-1]} | {c.outcome} | {error} |")
    (out / "results.md").write_text("\n".join(lines) + "\n")
    return results


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="experiment_manipulation", description=__doc__)
    parser.add_argument("command", nargs="?", default="run", choices=["run", "report", "merge"])
    parser.add_argument("parts", nargs="*", help="merge: the experiment folders to merge")
    parser.add_argument("--pairs", type=int, default=20)
    parser.add_argument("--pairs-from", type=int, default=0, help="first pair of this job")
    parser.add_argument("--pairs-to", type=int, help="one past the last pair (default --pairs)")
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--methods", default=",".join(METHODS))
    parser.add_argument("--layout", choices=LAYOUTS, default="clear")
    parser.add_argument("--first-seed", type=int, default=100)
    parser.add_argument(
        "--goal-radius-m",
        type=float,
        default=0.3,
        help="how far each goal control point lies from the start's, at most (metres)",
    )
    parser.add_argument(
        "--goal-tolerance-m",
        type=float,
        default=0.01,
        help="a trial ends when the planner's estimate is this close to the goal (metres)",
    )
    parser.add_argument("--trial-timeout", type=float, default=3600.0, help="wall seconds")
    parser.add_argument("--out", default="runs/experiment_manipulation")
    args = parser.parse_intermixed_args(argv)
    if args.pairs < 1 or args.steps < 1:
        print("experiment: --pairs and --steps must be >= 1", file=sys.stderr)
        return 2
    if not args.goal_tolerance_m >= 0.0:
        print(
            f"experiment: --goal-tolerance-m is {args.goal_tolerance_m}, expected >= 0",
            file=sys.stderr,
        )
        return 2
    if not 0.0 <= args.goal_radius_m <= 1.0:
        print(
            f"experiment: --goal-radius-m is {args.goal_radius_m}, expected 0 .. 1", file=sys.stderr
        )
        return 2
    if args.command != "merge" and args.parts:
        parser.error(f"folders {args.parts} are for merge only")
    if args.command == "merge":
        if not args.parts:
            parser.error("merge needs the experiment folders to merge")
        try:
            results = merge(pathlib.Path(args.out), [pathlib.Path(p) for p in args.parts])
        except ValueError as error:
            print(f"experiment: {error}", file=sys.stderr)
            return 1
        print(json.dumps(results))
        return 0 if results else 1
    last = args.pairs if args.pairs_to is None else args.pairs_to
    if not 0 <= args.pairs_from < last:
        parser.error(
            f"--pairs-from {args.pairs_from} and --pairs-to {last}: expected 0 <= from < to"
        )
    if args.command == "report":
        results = report(pathlib.Path(args.out))
        print(json.dumps(results))
        return 0 if results else 1
    return run_all(args)


if __name__ == "__main__":
    sys.exit(main())
