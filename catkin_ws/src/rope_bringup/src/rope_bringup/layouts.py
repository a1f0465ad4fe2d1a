"""Rope layouts for the manipulation experiment that a top-down image can tell apart.

A random b-spline through 6 control points in the workspace (what ``/sim/reset`` lays for a seed)
usually crosses or touches itself: where two strands meet, the image cannot say which pixels are
which strand, and no estimator recovers the order of the points along the rope. A *clear* layout
keeps every two points at least ``min_arc_m`` apart along the rope at least ``min_gap_m`` apart
on the table (``strand_gap_m``).

``clear_rope(rng, ...)``: a smooth curve of the rope's length, its heading a random smooth
function of arc length (turning by at most ``max_turn_rad`` over the rope), placed with its
centroid at a random point of ``centre_box_m`` and turned at random. ``clear_rope_near(rng,
start, ...)``: the start's curve bent by another smooth heading change, then shifted and turned a
little: a goal about as far from the start as ``radius_m`` says.
"""

from __future__ import annotations

import math

import numpy as np

NUM_POINTS = 65
HEADING_MODES = 4  # sines of arc length in the random heading


def strand_gap_m(points: np.ndarray, min_arc_m: float = 0.1) -> float:
    """The least distance between two points of the rope at least ``min_arc_m`` apart along it
    (inf when no two are that far apart)."""
    points = np.asarray(points, np.float64)
    if points.ndim != 2 or points.shape[1] != 2 or len(points) < 2:
        raise ValueError(f"points has shape {points.shape}, expected (N >= 2, 2)")
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    far = np.abs(arc[:, None] - arc[None, :]) >= min_arc_m
    if not far.any():
        return math.inf
    distance = np.linalg.norm(points[:, None] - points[None, :], axis=-1)
    return float(distance[far].min())


def _heading(rng: np.random.Generator, max_turn_rad: float) -> np.ndarray:
    """A smooth random heading change along the rope, s in [0, 1]: a sum of sines, scaled so
    that its range is at most max_turn_rad."""
    s = np.linspace(0.0, 1.0, NUM_POINTS)
    amplitude = rng.normal(size=HEADING_MODES) / np.arange(1, HEADING_MODES + 1)
    phase = rng.uniform(0.0, 2.0 * math.pi, HEADING_MODES)
    heading = sum(
        a * np.sin(math.pi * (k + 1) * s + p)
        for k, (a, p) in enumerate(zip(amplitude, phase, strict=True))
    )
    spread = heading.max() - heading.min()
    return heading * (rng.uniform(0.3, 1.0) * max_turn_rad / spread if spread > 0 else 0.0)


def _curve(heading: np.ndarray, length_m: float) -> np.ndarray:
    """Points of a curve of the given length with this heading at each point, centred."""
    step = length_m / (NUM_POINTS - 1)
    mid = 0.5 * (heading[1:] + heading[:-1])
    xy = np.concatenate(
        [[[0.0, 0.0]], np.cumsum(step * np.stack([np.cos(mid), np.sin(mid)], 1), 0)]
    )
    return xy - xy.mean(axis=0)


def _place(curve: np.ndarray, angle: float, centre: np.ndarray) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return curve @ np.array([[c, s], [-s, c]]) + centre


def clear_rope(
    rng: np.random.Generator,
    length_m: float = 1.0,
    centre_box_m: tuple[float, float, float, float] = (-0.12, 0.02, -0.12, 0.12),
    max_turn_rad: float = 1.5 * math.pi,
) -> tuple[np.ndarray, dict]:
    """A random smooth rope of ``length_m`` (65 points, metres) and its parameters: the heading
    (radians per point), the turn and the centre. ``centre_box_m`` is (x_min, x_max, y_min,
    y_max)."""
    if not length_m > 0:
        raise ValueError(f"length_m is {length_m}, expected > 0")
    x0, x1, y0, y1 = centre_box_m
    if not (x0 <= x1 and y0 <= y1):
        raise ValueError(f"centre_box_m is {centre_box_m}, expected (x_min, x_max, y_min, y_max)")
    heading = _heading(rng, max_turn_rad)
    angle = rng.uniform(-math.pi, math.pi)
    centre = np.array([rng.uniform(x0, x1), rng.uniform(y0, y1)])
    points = _place(_curve(heading, length_m), angle, centre)
    return points, {"heading": heading, "angle": angle, "centre": centre, "length_m": length_m}


def clear_rope_near(
    rng: np.random.Generator, start: dict, radius_m: float, max_turn_rad: float = 0.75 * math.pi
) -> np.ndarray:
    """A goal near the rope ``clear_rope`` described by ``start``: its heading bent by a smooth
    change of up to ``max_turn_rad``, scaled by radius_m / 0.3, its centre moved by up to
    radius_m / 2 and its turn changed by up to radius_m / 2 radians."""
    if not 0.0 <= radius_m <= 1.0:
        raise ValueError(f"radius_m is {radius_m}, expected 0 .. 1")
    scale = radius_m / 0.3
    heading = start["heading"] + scale * _heading(rng, max_turn_rad)
    angle = start["angle"] + rng.uniform(-0.5, 0.5) * radius_m
    shift = rng.normal(size=2)
    shift *= rng.uniform(0.0, 0.5 * radius_m) / max(np.linalg.norm(shift), 1e-12)
    return _place(_curve(heading, start["length_m"]), angle, start["centre"] + shift)


def survey(layout: str, seeds: range, radius_m: float = 0.3, min_gap_m: float = 0.03) -> dict:
    """For each seed, the start and goal ``experiment_manipulation`` would try for it: the shares
    reachable, clear of themselves (strand gap of at least min_gap_m), and both."""
    from tqdm import tqdm  # noqa: PLC0415

    from rope_bringup import goals  # noqa: PLC0415  (rosrun tools; not needed by the layouts)

    rows = []
    for seed in tqdm(seeds, desc=f"{layout} ropes", unit="seed"):
        if layout == "clear":
            rng = np.random.default_rng(seed)
            start, shape = clear_rope(rng)
            goal = clear_rope_near(rng, shape, radius_m)
        elif layout == "bspline":
            start = goals.goal_from_seed(seed)
            goal = goals.goal_near_seed(seed + 500000, seed, radius_m)
        else:
            raise ValueError(f"layout is {layout!r}, expected clear or bspline")
        clear = [strand_gap_m(p) >= min_gap_m for p in (start, goal)]
        reach = goals.all_reachable(np.concatenate([start, goal]))
        rows.append((clear[0], clear[0] and clear[1], reach, reach and clear[0] and clear[1]))
    share = np.mean(np.array(rows, float), axis=0)
    return {
        "layout": layout,
        "seeds": len(rows),
        "start_clear": float(share[0]),
        "both_clear": float(share[1]),
        "both_reachable": float(share[2]),
        "both_clear_and_reachable": float(share[3]),
    }


def main(argv: list[str] | None = None) -> int:
    """``python -m rope_bringup.layouts --layout L --seeds A:B``: one JSON line of survey shares."""
    import argparse  # noqa: PLC0415
    import json  # noqa: PLC0415
    import sys  # noqa: PLC0415

    parser = argparse.ArgumentParser(prog="rope_bringup.layouts", description=survey.__doc__)
    parser.add_argument("--layout", choices=["clear", "bspline"], default="clear")
    parser.add_argument("--seeds", default="2000:2200", help="A:B, the seeds A .. B - 1")
    parser.add_argument("--goal-radius-m", type=float, default=0.3)
    args = parser.parse_args(argv)
    try:
        first, last = (int(v) for v in args.seeds.split(":"))
    except ValueError:
        print(f"layouts: --seeds is {args.seeds!r}, expected A:B", file=sys.stderr)
        return 2
    if not 0 <= first < last:
        print(f"layouts: --seeds is {args.seeds!r}, expected 0 <= A < B", file=sys.stderr)
        return 2
    print(json.dumps(survey(args.layout, range(first, last), args.goal_radius_m)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
