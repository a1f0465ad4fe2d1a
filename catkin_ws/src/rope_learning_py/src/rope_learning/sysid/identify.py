"""``identify_sim_params``: the rope parameters under which panda_bullet_sim reproduces recorded
motion, found with the cross-entropy method (``cem``) over the simulator's replay of the
recording (``replay``). See the package README for the command line and the measurements."""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import pathlib
import sys
import time

import numpy as np
import yaml

from rope_learning.sysid import motion as motion_io
from rope_learning.sysid.cem import CemSettings, EvaluationCache, ParamRange, cem_minimize
from rope_learning.sysid.replay import ReplayError, check_params, replay_many

#: The physical rope parameters identification may search, with default ranges (log spaced).
SEARCHABLE = {
    "bending_stiffness_nm2": (5e-5, 5e-3),
    "friction_coefficient": (0.1, 1.0),
    "damping_per_s": (1.0, 100.0),
    "linear_density_kg_per_m": (0.03, 0.3),
    "radius_m": (0.003, 0.012),
}
DEFAULT_KEYS = list(SEARCHABLE)

#: A key whose scan changes the cost by less than this factor over its range is reported as not
#: pinned down by the recording.
SPREAD_PINNED = 2.0

MOTION_FILE = "motion.txt"
CACHE_FILE = "evaluations.jsonl"
RUN_FILE = "run.json"
PARAMS_FILE = "params.yaml"
REPORT_FILE = "report.json"
CEM_PLOT = "cem.png"
SCAN_PLOT = "scan.png"


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="identify_sim_params",
        description="Finds the rope parameters under which the simulator reproduces recorded "
        "motion (cross-entropy method over replays of the recording).",
    )
    source = p.add_mutually_exclusive_group(required=True)
    source.add_argument("--data", help="a dynamics dataset (generate_dataset --kind dynamics)")
    source.add_argument("--bag", nargs="+", help="trial rosbags (scripts/run_trial)")
    p.add_argument("--out", required=True, help="folder for params.yaml, report.json, plots")
    p.add_argument(
        "--states",
        choices=sorted(motion_io.STATE_TOPICS),
        default="true",
        help="bags: the true states (/rope/state_true) or the estimated ones (/rope/state)",
    )
    p.add_argument(
        "--replay",
        choices=motion_io.REPLAY_MODES,
        default="auto",
        help="bags: replay each action along the TCP path the arm took (/executor/action) where "
        "the bag has it (auto), only so (path), or as the generator's scripted drag (scripted)",
    )
    p.add_argument("--sequences", type=int, help="--data: use the first N sequences")
    p.add_argument("--steps", type=int, help="--data: use the first T actions of each")
    p.add_argument(
        "--state-noise-m",
        type=float,
        default=0.0,
        help="add smooth noise of this RMS per point to every recorded state (an estimator's "
        "error, for studies); 0: none",
    )
    p.add_argument("--noise-seed", type=int, default=0)
    p.add_argument(
        "--keys",
        default=",".join(DEFAULT_KEYS),
        help=f"comma-separated parameters to search (default {','.join(DEFAULT_KEYS)})",
    )
    p.add_argument(
        "--range",
        action="append",
        default=[],
        metavar="KEY=LOW:HIGH",
        help="search range of one key (defaults in the README); repeatable",
    )
    p.add_argument(
        "--params",
        help="rope parameter file the search starts from "
        "(default: panda_bullet_sim's config/rope.yaml)",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a start parameter; repeatable",
    )
    defaults = CemSettings()
    p.add_argument("--population", type=int, default=defaults.population)
    p.add_argument("--elites", type=int, default=defaults.elites)
    p.add_argument("--iterations", type=int, default=defaults.iterations)
    p.add_argument(
        "--polish-rounds",
        type=int,
        default=defaults.polish_rounds,
        help="rounds of the local search from the CEM's best (0: none)",
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--horizon", type=int, default=10, help="actions per open-loop window")
    p.add_argument("--jobs", type=int, default=2, help="simulator processes at a time")
    p.add_argument(
        "--scan",
        type=int,
        default=9,
        help="points per key of the identifiability scan (0: no scan)",
    )
    p.add_argument(
        "--reference",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="also measure these parameters (the truth, when it is known); repeatable",
    )
    p.add_argument(
        "--evaluate-data",
        metavar="FILE.h5",
        help="also measure start, found and reference parameters on this recording "
        "(a clean one, when identifying from noisy states)",
    )
    p.add_argument(
        "--evaluate-states",
        choices=sorted(motion_io.STATE_TOPICS),
        help="bags: also measure start, found and reference parameters on the bags' states of "
        "this kind (the true ones, when identifying from the estimates)",
    )
    p.add_argument("--no-resume", action="store_true", help="start over, discarding DIR's cache")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.add_argument(
        "--json", action="store_true", help="print the found values and the costs as one JSON line"
    )
    return p


def key_values(items: list[str], what: str) -> dict[str, float]:
    values = {}
    for item in items:
        key, sep, text = item.partition("=")
        try:
            if not sep:
                raise ValueError
            values[key.strip()] = float(text)
        except ValueError:
            raise ValueError(f"{what} '{item}' is not KEY=VALUE with a number") from None
    return values


def search_ranges(keys_text: str, range_items: list[str]) -> list[ParamRange]:
    keys = [k.strip() for k in keys_text.split(",") if k.strip()]
    if not keys:
        raise ValueError("--keys is empty")
    unknown = [k for k in keys if k not in SEARCHABLE]
    if unknown:
        raise ValueError(
            f"--keys names {', '.join(unknown)}: not searchable (searchable: "
            f"{', '.join(SEARCHABLE)})"
        )
    if len(set(keys)) != len(keys):
        raise ValueError(f"--keys names a key twice: {keys_text}")
    bounds = {k: SEARCHABLE[k] for k in keys}
    for item in range_items:
        key, sep, text = item.partition("=")
        low, colon, high = text.partition(":")
        if not sep or not colon:
            raise ValueError(f"--range '{item}' is not KEY=LOW:HIGH")
        if key not in bounds:
            raise ValueError(f"--range '{item}': {key} is not among --keys ({', '.join(keys)})")
        try:
            bounds[key] = (float(low), float(high))
        except ValueError:
            raise ValueError(f"--range '{item}': LOW and HIGH must be numbers") from None
    return [ParamRange(k, lo, hi, log=True) for k, (lo, hi) in bounds.items()]


def load_motion(args: argparse.Namespace, horizon: int) -> motion_io.Motion:
    if args.bag:
        if args.sequences is not None or args.steps is not None:
            raise ValueError("--sequences and --steps are for --data")
        recorded = motion_io.from_bags(args.bag, args.states, chunk=horizon, replay=args.replay)
    else:
        recorded = motion_io.from_dynamics_h5(args.data, args.sequences, args.steps)
    if args.state_noise_m:
        recorded = motion_io.with_smooth_noise(recorded, args.state_noise_m, args.noise_seed)
    return recorded


def fingerprint(args, ranges, motion_text: str, base: dict, settings: CemSettings) -> dict:
    """What a run's cache depends on: a folder holding another run's cache is refused."""
    return {
        "motion_sha1": hashlib.sha1(motion_text.encode()).hexdigest(),
        "ranges": [[r.key, r.low, r.high] for r in ranges],
        "start": {r.key: base[r.key] for r in ranges},
        "base_params": base,
        **vars(settings),
        "horizon": args.horizon,
    }


def prepare_out(out: pathlib.Path, run: dict, resume: bool) -> None:
    """Checks that DIR's earlier run had the same settings (or starts over with --no-resume)."""
    out.mkdir(parents=True, exist_ok=True)
    run_path, cache_path = out / RUN_FILE, out / CACHE_FILE
    if resume and run_path.is_file():
        before = json.loads(run_path.read_text())
        changed = [k for k in run if before.get(k) != run[k]]
        if changed:
            key = changed[0]
            raise ValueError(
                f"{out} holds a run with other settings ({key}: {before.get(key)!r} there, "
                f"{run[key]!r} now); use another --out or --no-resume"
            )
    elif cache_path.exists():
        cache_path.unlink()
    run_path.write_text(json.dumps(run, indent=2) + "\n")


def costs_of(result: dict) -> dict:
    return {k: result.get(k) for k in ("cost", "one_step_m", "horizon_m", "failed", "refused")}


def write_params(path: pathlib.Path, base: dict, found: dict[str, float], source: str) -> None:
    params = {**base, **found}
    header = (
        "# Rope parameters identified by identify_sim_params from " + source + "\n"
        "# (searched: " + ", ".join(found) + "). Takes --params of generate_dataset, bench_sim,\n"
        "# replay_motion and sim_node's ~rope_params.\n"
    )
    path.write_text(header + yaml.safe_dump(params, sort_keys=False))


def plot_cem(path: pathlib.Path, history: list[dict], start_cost: float) -> None:
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    its = [h["iteration"] for h in history]
    fig, ax = plt.subplots(figsize=(5.5, 3.5))
    ax.semilogy(its, [1000 * h["best_cost"] for h in history], "o-", label="best of iteration")
    ax.semilogy(its, [1000 * h["median_cost"] for h in history], "s--", label="median")
    ax.axhline(1000 * start_cost, color="grey", lw=1, ls=":", label="start parameters")
    ax.set_xlabel("CEM iteration")
    ax.set_ylabel("cost: one-step + horizon deviation (mm)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_scan(path, scan: dict, ranges, found, reference: dict[str, float]) -> None:
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    fig, axes = plt.subplots(1, len(ranges), figsize=(3.0 * len(ranges), 3.0), squeeze=False)
    for ax, r in zip(axes[0], ranges, strict=True):
        points = scan[r.key]
        ax.loglog(
            [p["value"] for p in points],
            [1000 * p["one_step_m"] for p in points],
            "o-",
            label="one step",
        )
        ax.loglog(
            [p["value"] for p in points],
            [1000 * p["horizon_m"] for p in points if p["horizon_m"] is not None]
            or [math.nan] * len(points),
            "s-",
            label="horizon",
        )
        ax.axvline(found[r.key], color="k", lw=1, label="found")
        if r.key in reference:
            ax.axvline(reference[r.key], color="tab:red", lw=1, ls="--", label="reference")
        ax.set_title(r.key, fontsize=9)
        ax.set_xlabel("value (others at the found ones)", fontsize=8)
        ax.grid(alpha=0.3, which="both")
    axes[0][0].set_ylabel("deviation (mm)")
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


class UsageError(ValueError):
    """A bad option (exit status 2); the text names the option and the value."""


def checked_options(args: argparse.Namespace):
    """(CEM settings, ranges, start parameters, reference values) from the
    options; UsageError naming the option and the value for anything the search or the
    simulator would refuse."""
    import rospkg  # noqa: PLC0415

    try:
        for name in ("population", "iterations", "horizon", "jobs"):
            if getattr(args, name) < 1:
                raise ValueError(f"--{name} is {getattr(args, name)}, expected at least 1")
        if args.scan < 0 or args.scan == 1:
            raise ValueError(f"--scan is {args.scan}, expected 0 (none) or at least 2")
        if args.evaluate_states and not args.bag:
            raise ValueError("--evaluate-states is for --bag (--evaluate-data for --data)")
        if not (args.state_noise_m >= 0 and math.isfinite(args.state_noise_m)):
            raise ValueError(f"--state-noise-m is {args.state_noise_m}, expected >= 0 metres")
        settings = CemSettings(
            args.population,
            args.elites,
            args.iterations,
            args.seed,
            polish_rounds=args.polish_rounds,
        )
        ranges = search_ranges(args.keys, args.range)
        params_file = args.params or str(
            pathlib.Path(rospkg.RosPack().get_path("panda_bullet_sim")) / "config" / "rope.yaml"
        )
        base = check_params(params_file, key_values(args.set, "--set"))
        for r in ranges:  # the range's ends must be parameters the simulator takes
            for end in (r.low, r.high):
                try:
                    check_params(params_file, {r.key: end})
                except ValueError as error:
                    raise ValueError(f"range of {r.key} {r.low}:{r.high}: {error}") from None
        reference = key_values(args.reference, "--reference")
        if reference:
            check_params(params_file, reference)
    except ValueError as error:
        raise UsageError(str(error)) from None
    return settings, ranges, base, reference


def identify(args: argparse.Namespace) -> int:
    from tqdm import tqdm  # noqa: PLC0415

    settings, ranges, base, reference = checked_options(args)

    log = (lambda text: None) if args.json else (lambda text: print(text, file=sys.stderr))
    out = pathlib.Path(args.out)
    recorded = load_motion(args, args.horizon)
    out.mkdir(parents=True, exist_ok=True)
    motion_path = out / MOTION_FILE
    motion_io.write_motion(recorded, motion_path)
    run = fingerprint(args, ranges, motion_path.read_text(), base, settings)
    prepare_out(out, run, resume=not args.no_resume)
    log(
        f"identify_sim_params: {recorded.actions} actions in {len(recorded.sequences)} sequences "
        f"({recorded.source.get('kind')}"
        + (f", {recorded.path_actions} along the arm's path" if recorded.path_actions else "")
        + f"), {len(ranges)} keys, {settings.iterations} x "
        f"{settings.population} replays and {settings.polish_rounds} polish rounds of "
        f"{2 * len(ranges)}, {args.jobs} jobs"
    )

    base_file = out / "start_params.yaml"
    base_file.write_text(yaml.safe_dump(base, sort_keys=False))

    def evaluate(candidates, desc="replays", motion=motion_path):
        with tqdm(total=len(candidates), desc=desc, disable=args.quiet, leave=False) as bar:
            return replay_many(motion, base_file, candidates, args.horizon, args.jobs, bar)

    cache = EvaluationCache(out / CACHE_FILE)
    started = time.monotonic()

    def on_iteration(i: int, record: dict) -> None:
        what = (
            f"polish round {i - settings.iterations + 1}/{settings.polish_rounds}"
            if record.get("polish")
            else f"CEM iteration {i + 1}/{settings.iterations}"
        )
        log(
            f"{what}: best {1000 * record['best_cost']:.3f} mm, "
            f"best so far {1000 * record['best_so_far']:.3f} mm"
        )

    start = {r.key: float(base[r.key]) for r in ranges}
    result = cem_minimize(evaluate, ranges, start, settings, cache, on_iteration)
    search_s = time.monotonic() - started
    measured = {"start": costs_of(result.start_outcome), "found": costs_of(result.best_outcome)}
    if reference:
        measured["reference"] = costs_of(evaluate([reference], "reference")[0])

    scan = {}
    if args.scan:
        # per key: the grid over its range and the found value itself, the others at the found
        grids = {
            r.key: sorted(
                {r.from_unit(float(u)) for u in np.linspace(0, 1, args.scan)} | {result.best[r.key]}
            )
            for r in ranges
        }
        candidates = [{**result.best, key: v} for key, grid in grids.items() for v in grid]
        outcomes = iter(evaluate(candidates, "identifiability scan"))
        for key, grid in grids.items():
            scan[key] = [{"value": v, **costs_of(next(outcomes))} for v in grid]
        plot_scan(out / SCAN_PLOT, scan, ranges, result.best, reference)

    evaluated_on = {}
    clean = None
    if args.evaluate_data:
        clean = motion_io.from_dynamics_h5(args.evaluate_data, args.sequences, args.steps)
        evaluated = args.evaluate_data
    elif args.evaluate_states:
        clean = motion_io.from_bags(
            args.bag, args.evaluate_states, chunk=args.horizon, replay=args.replay
        )
        evaluated = f"{', '.join(args.bag)} ({motion_io.STATE_TOPICS[args.evaluate_states]})"
    if clean is not None:
        clean_path = out / "evaluate_motion.txt"
        motion_io.write_motion(clean, clean_path)
        named = {
            "start": start,
            "found": result.best,
            **({"reference": reference} if reference else {}),
        }
        outcomes = evaluate(list(named.values()), "evaluation", clean_path)
        evaluated_on = {
            "path": evaluated,
            **{name: costs_of(o) for name, o in zip(named, outcomes, strict=True)},
        }

    source = args.data or ", ".join(args.bag)
    write_params(out / PARAMS_FILE, base, result.best, source)
    plot_cem(out / CEM_PLOT, result.history, result.start_cost)
    report = {
        "source": recorded.source,
        "actions": recorded.actions,
        "sequences": len(recorded.sequences),
        "identity_deviation_m": recorded.identity_deviation_m(),
        "horizon": args.horizon,
        "keys": [r.key for r in ranges],
        "ranges": {r.key: [r.low, r.high] for r in ranges},
        "start_values": start,
        "found_values": result.best,
        "reference_values": reference,
        "costs": measured,
        "evaluated_on": evaluated_on,
        "cem": {
            "population": settings.population,
            "elites": settings.elites,
            "iterations": settings.iterations,
            "polish_rounds": settings.polish_rounds,
            "seed": settings.seed,
            "replays": result.evaluations,
            "from_cache": result.cached,
            "history": result.history,
        },
        "search_wall_s": search_s,
        # the simulator's own time over every replay of the search, this run's or the cache's:
        # what the search costs, also after a resume
        "search_replay_s": sum(float(e.get("wall_s", 0.0)) for e in cache.entries.values()),
        "jobs": args.jobs,
        "scan": scan,
        "scan_spread": {
            key: max(p["cost"] for p in points) / min(p["cost"] for p in points)
            for key, points in scan.items()
        },
        "params_file": str(out / PARAMS_FILE),
    }
    (out / REPORT_FILE).write_text(json.dumps(report, indent=2) + "\n")
    if args.json:
        print(
            json.dumps(
                {
                    "found_values": result.best,
                    "costs": measured,
                    "evaluated_on": evaluated_on,
                    "params_file": str(out / PARAMS_FILE),
                    "search_wall_s": search_s,
                }
            )
        )
    else:
        print(summary_text(report))
    return 0


def summary_text(report: dict) -> str:
    lines = [
        f"{report['actions']} actions, identity deviation "
        f"{1000 * report['identity_deviation_m']:.2f} mm; {report['cem']['replays']} replays "
        f"in {report['search_wall_s']:.0f} s ({report['cem']['from_cache']} from the cache)",
        f"{'parameters':<12}{'one-step mm':>13}{str(report['horizon']) + '-step mm':>12}",
    ]

    def row(name: str, c: dict) -> str:
        horizon = c["horizon_m"]
        return (
            f"{name:<12}{1000 * c['one_step_m']:>13.3f}"
            f"{(1000 * horizon if horizon is not None else math.nan):>12.3f}"
        )

    lines += [row(name, c) for name, c in report["costs"].items()]
    evaluated = report.get("evaluated_on") or {}
    lines += [row(f"{name} (eval)", c) for name, c in evaluated.items() if name != "path"]
    if evaluated:
        lines.append(f"(eval): measured on {evaluated['path']}")
    lines.append("found: " + ", ".join(f"{k}={v:.4g}" for k, v in report["found_values"].items()))
    loose = [k for k, spread in report["scan_spread"].items() if spread < SPREAD_PINNED]
    if loose:
        lines.append(
            f"not pinned down by this recording (the cost changes by less than "
            f"{SPREAD_PINNED:g} times over the range): {', '.join(loose)}"
        )
    lines.append(f"wrote {report['params_file']} and report.json, cem.png, scan.png beside it")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        return identify(args)
    except UsageError as error:
        print(f"identify_sim_params: {error}", file=sys.stderr)
        return 2
    except (ValueError, OSError, ReplayError, KeyError) as error:
        print(f"identify_sim_params: {error}", file=sys.stderr)
        return 1
