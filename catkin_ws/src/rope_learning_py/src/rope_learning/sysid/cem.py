"""The cross-entropy method over a box of parameters, resumable and deterministic.

Each parameter is searched in a unit coordinate u in [0, 1] of its range (logarithmic for a
``log`` range, so that 1e-4 and 1e-3 are as far apart as 1e-3 and 1e-2). Iteration i draws its
population from a Gaussian (a mean and a full covariance over the coordinates) with a generator
seeded by (seed, i), clipped to the box; the elites' mean and covariance give the next Gaussian
(about the mean they were drawn from, so that the search widens towards a minimum outside its
cloud instead of shrinking before it gets there; smoothed with the last, widened by an
exploration spread that falls to none at the last iteration, and never narrower than ``min_std``
along any direction). A local pattern search along the last distribution's principal axes then
finds the floor of the valley the CEM has found. The full
covariance lets the search follow a valley that runs across the keys: a rope's motion pins down
the ratio of bending stiffness to mass far better than either alone. The first
iteration's first candidate is the start point, so the start's cost is always measured. Every
evaluated candidate goes into a cache (a JSON-lines file): a run started again with the same
settings draws the same candidates and takes their costs from the cache, so an interrupted run
resumes where it stopped and ends exactly as an uninterrupted one would."""

from __future__ import annotations

import json
import math
import pathlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class ParamRange:
    """One searched parameter: its key, its range and whether it is searched in log space."""

    key: str
    low: float
    high: float
    log: bool = True

    def __post_init__(self) -> None:
        if not (math.isfinite(self.low) and math.isfinite(self.high)) or not self.low < self.high:
            raise ValueError(
                f"range of {self.key} is {self.low}:{self.high}, expected finite LOW < HIGH"
            )
        if self.log and self.low <= 0:
            raise ValueError(
                f"range of {self.key} is {self.low}:{self.high}: a log range needs LOW > 0"
            )

    def to_unit(self, value: float) -> float:
        if self.log:
            return math.log(value / self.low) / math.log(self.high / self.low)
        return (value - self.low) / (self.high - self.low)

    def from_unit(self, u: float) -> float:
        u = min(max(u, 0.0), 1.0)
        if self.log:
            return float(self.low * (self.high / self.low) ** u)
        return float(self.low + u * (self.high - self.low))


@dataclass
class CemSettings:
    population: int = 20
    elites: int = 5
    iterations: int = 12
    seed: int = 0
    initial_std: float = 0.25  # in unit coordinates: a quarter of each range
    min_std: float = 0.002  # the search never collapses below this
    smoothing: float = 0.8  # weight of the elites' statistics against the previous ones
    # Extra spread added to every iteration's distribution, falling linearly to none at the last
    # (noisy CEM: keeps the search from narrowing down along a flat direction too early)
    exploration_std: float = 0.05
    polish_rounds: int = 30  # most rounds of the local search after the CEM (0: none)
    polish_tolerance: float = 1e-3  # the local search ends when every step is shorter (unit)

    def __post_init__(self) -> None:
        if self.population < 2:
            raise ValueError(f"population is {self.population}, expected at least 2")
        if not 1 <= self.elites < self.population:
            raise ValueError(
                f"elites is {self.elites}, expected 1 to population - 1 ({self.population - 1})"
            )
        if self.iterations < 1:
            raise ValueError(f"iterations is {self.iterations}, expected at least 1")
        if not 0 < self.initial_std <= 1:
            raise ValueError(f"initial_std is {self.initial_std}, expected 0 < std <= 1")
        if not self.polish_tolerance > 0:
            raise ValueError(f"polish_tolerance is {self.polish_tolerance}, expected > 0")
        if not 0 <= self.exploration_std <= 1:
            raise ValueError(f"exploration_std is {self.exploration_std}, expected 0 to 1")
        if self.polish_rounds < 0:
            raise ValueError(f"polish_rounds is {self.polish_rounds}, expected >= 0")
        if not 0 < self.smoothing <= 1:
            raise ValueError(f"smoothing is {self.smoothing}, expected 0 < smoothing <= 1")


@dataclass
class CemResult:
    best: dict[str, float]
    best_cost: float
    start_cost: float
    history: list[dict] = field(default_factory=list)  # per iteration: costs, mean, std
    evaluations: int = 0
    cached: int = 0
    covariance_unit: np.ndarray | None = None  # the last search distribution's, unit coordinates
    start_outcome: dict = field(default_factory=dict)  # evaluate's result for the start
    best_outcome: dict = field(default_factory=dict)  # and for the best


class EvaluationCache:
    """Costs of evaluated candidates, one JSON line each, keyed by (iteration, index, values)."""

    def __init__(self, path: pathlib.Path | None) -> None:
        self.path = path
        self.entries: dict[tuple, dict] = {}
        if path is not None and path.is_file():
            lines = path.read_text().splitlines()
            for number, line in enumerate(lines, 1):
                if not line.strip():
                    continue
                try:
                    entry = json.loads(line)
                    key = self._key(entry["iteration"], entry["index"], entry["values"])
                except (json.JSONDecodeError, KeyError, TypeError, AttributeError):
                    if number == len(lines):
                        continue  # the last line, cut off by a kill: evaluated again
                    raise ValueError(f"{path}:{number}: not an evaluation record") from None
                self.entries[key] = entry

    @staticmethod
    def _key(iteration: int, index: int, values: dict[str, float]) -> tuple:
        return (iteration, index, tuple(sorted((k, f"{v:.12g}") for k, v in values.items())))

    def get(self, iteration: int, index: int, values: dict[str, float]) -> dict | None:
        return self.entries.get(self._key(iteration, index, values))

    def put(self, iteration: int, index: int, values: dict[str, float], result: dict) -> None:
        entry = {"iteration": iteration, "index": index, "values": values, **result}
        self.entries[self._key(iteration, index, values)] = entry
        if self.path is not None:
            with self.path.open("a") as out:
                out.write(json.dumps(entry) + "\n")


#: evaluate(list of candidates) -> one result per candidate, each with a "cost" (lower is better;
#: the rest is kept in the history and the cache).
Evaluate = Callable[[list[dict[str, float]]], list[dict]]


def cem_minimize(
    evaluate: Evaluate,
    ranges: Sequence[ParamRange],
    start: dict[str, float],
    settings: CemSettings,
    cache: EvaluationCache | None = None,
    on_iteration: Callable[[int, dict], None] | None = None,
) -> CemResult:
    """Minimises ``evaluate``'s cost over the box of ``ranges`` from ``start`` (values inside the
    ranges; outside, they are clipped to them). Returns the best candidate seen."""
    cache = cache or EvaluationCache(None)
    keys = [r.key for r in ranges]
    for r in ranges:
        if r.key not in start:
            raise ValueError(f"the start has no value for {r.key}")
    mean = np.array([min(max(r.to_unit(start[r.key]), 0.0), 1.0) for r in ranges])
    dims = len(ranges)
    cov = np.eye(dims) * settings.initial_std**2
    best, best_cost, start_cost = None, math.inf, math.nan
    result = CemResult(best={}, best_cost=math.inf, start_cost=math.nan)
    for iteration in range(settings.iterations):
        rng = np.random.default_rng([settings.seed, iteration])
        factor = np.linalg.cholesky(cov)
        units = np.clip(mean + rng.normal(size=(settings.population, dims)) @ factor.T, 0, 1)
        if iteration == 0:
            units[0] = mean
        candidates = [
            {r.key: r.from_unit(u) for r, u in zip(ranges, row, strict=True)} for row in units
        ]
        values, outcomes = _costs(evaluate, cache, iteration, candidates, result)
        if iteration == 0:
            start_cost = float(values[0])
            result.start_outcome = outcomes[0]
        order = np.argsort(values, kind="stable")
        if values[order[0]] < best_cost:
            best_cost = float(values[order[0]])
            best = candidates[order[0]]
            result.best_outcome = outcomes[order[0]]
        elite_units = units[order[: settings.elites]]
        a = settings.smoothing
        elite_mean = elite_units.mean(axis=0)
        explore = settings.exploration_std * max(0.0, 1 - (iteration + 1) / settings.iterations)
        # About the mean they were drawn from, not their own: when the elites lie to one side
        # the distribution widens that way instead of shrinking before it gets there.
        centred = elite_units - mean
        cov = (
            a * (centred.T @ centred) / settings.elites
            + (1 - a) * cov
            + np.eye(dims) * (settings.min_std**2 + explore**2)
        )
        mean = a * elite_mean + (1 - a) * mean
        record = {
            "iteration": iteration,
            "best_cost": float(values[order[0]]),
            "median_cost": float(np.median(values)),
            "best_so_far": best_cost,
            "mean": {k: r.from_unit(m) for k, r, m in zip(keys, ranges, mean, strict=True)},
            "std_unit": {k: float(s) for k, s in zip(keys, np.sqrt(np.diag(cov)), strict=True)},
        }
        result.history.append(record)
        if on_iteration is not None:
            on_iteration(iteration, record)
    result.covariance_unit = cov
    if settings.polish_rounds:
        best, best_cost = _polish(
            evaluate, ranges, best, best_cost, cov, settings, cache, result, on_iteration
        )
    result.best = dict(best)
    result.best_cost = best_cost
    result.start_cost = start_cost
    return result


def _costs(evaluate, cache, iteration, candidates, result) -> tuple[np.ndarray, list[dict]]:
    """The costs of one batch of candidates and their outcomes: from the cache, or evaluated (and
    cached)."""
    costs: list[dict | None] = [cache.get(iteration, i, c) for i, c in enumerate(candidates)]
    missing = [i for i, c in enumerate(costs) if c is None]
    result.cached += len(candidates) - len(missing)
    if missing:
        fresh = evaluate([candidates[i] for i in missing])
        if len(fresh) != len(missing):
            raise RuntimeError(f"evaluate returned {len(fresh)} results for {len(missing)}")
        for i, outcome in zip(missing, fresh, strict=True):
            if "cost" not in outcome or not isinstance(outcome["cost"], int | float):
                raise RuntimeError(f"evaluate returned no numeric cost: {outcome}")
            cache.put(iteration, i, candidates[i], outcome)
            costs[i] = cache.get(iteration, i, candidates[i])
    result.evaluations += len(candidates)
    values = np.array([c["cost"] for c in costs], dtype=float)
    return np.where(np.isfinite(values), values, math.inf), costs


def _polish(evaluate, ranges, best, best_cost, cov, settings, cache, result, on_iteration):
    """A local pattern search from the CEM's best along the principal axes of its last
    distribution (so along and across a valley the search has found): each round tries a step
    either way along every axis (and the last successful move once more) and moves to the best if
    it is better, doubling that axis's step, else halves every step; it ends when every step is
    shorter than ``polish_tolerance``. The CEM finds the valley; this finds its floor, which the
    CEM's sampling reaches only slowly."""
    x = np.array([r.to_unit(best[r.key]) for r in ranges])
    variances, axes = np.linalg.eigh(cov)
    steps = np.clip(2 * np.sqrt(np.maximum(variances, 0)), 0.01, 0.1)
    moved = None  # the last successful move, tried again (a pattern move) in the next round
    for k in range(settings.polish_rounds):
        if steps.max() < settings.polish_tolerance:
            break
        iteration = settings.iterations + k
        units = [
            np.clip(x + sign * step * axis, 0, 1)
            for step, axis in zip(steps, axes.T, strict=True)
            for sign in (1, -1)
        ]
        if moved is not None:
            units.append(np.clip(x + moved, 0, 1))
        candidates = [
            {r.key: r.from_unit(u) for r, u in zip(ranges, row, strict=True)} for row in units
        ]
        values, outcomes = _costs(evaluate, cache, iteration, candidates, result)
        j = int(np.argmin(values))
        if values[j] < best_cost:
            result.best_outcome = outcomes[j]
            # a success: move there, and try a longer step along that axis next time (a valley
            # the CEM narrowed down too early is followed instead of crept along)
            moved = units[j] - x
            x, best_cost, best = units[j], float(values[j]), candidates[j]
            if j < 2 * len(steps):
                steps[j // 2] = min(2 * steps[j // 2], 0.25)
        else:
            moved = None
            steps = steps * 0.5
        record = {
            "iteration": iteration,
            "polish": True,
            "best_cost": float(values[j]),
            "median_cost": float(np.median(values)),
            "best_so_far": best_cost,
            "mean": dict(best),
            "std_unit": {r.key: float(np.abs(axes[i] * steps).max()) for i, r in enumerate(ranges)},
        }
        result.history.append(record)
        if on_iteration is not None:
            on_iteration(iteration, record)
    return best, best_cost
