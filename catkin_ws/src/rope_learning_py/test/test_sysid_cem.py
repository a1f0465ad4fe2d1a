"""The cross-entropy method of identify_sim_params: it finds a known minimum, follows a valley
across keys, and resumes an interrupted run exactly."""

import json

import pytest

from rope_learning.sysid.cem import CemSettings, EvaluationCache, ParamRange, cem_minimize

pytestmark = pytest.mark.unit

RANGES = [ParamRange("a", 1e-4, 1e-2), ParamRange("b", 0.1, 1.0), ParamRange("c", -2.0, 2.0, False)]
TRUE = {"a": 1.5e-3, "b": 0.3, "c": 0.5}


def quadratic(candidates):
    """A quadratic bowl in the unit coordinates, minimum 0 at TRUE; a and b only through a valley
    along their sum (what bending stiffness and mass do to the rope's motion) plus a weak term."""
    out = []
    for c in candidates:
        u = {r.key: r.to_unit(c[r.key]) - r.to_unit(TRUE[r.key]) for r in RANGES}
        cost = 40 * (u["a"] - u["b"]) ** 2 + 2 * (u["a"] + u["b"]) ** 2 + 10 * u["c"] ** 2
        out.append({"cost": cost})
    return out


@pytest.mark.parametrize("seed", range(5))
def test_finds_the_minimum_of_a_quadratic(seed):
    start = {"a": 1e-3, "b": 0.8, "c": -1.5}
    result = cem_minimize(quadratic, RANGES, start, CemSettings(seed=seed))
    assert result.start_cost > 1.0
    assert result.best_cost < 1e-3
    for r in RANGES:
        assert abs(r.to_unit(result.best[r.key]) - r.to_unit(TRUE[r.key])) < 0.03, r.key
    costs = [h["best_so_far"] for h in result.history]
    assert costs == sorted(costs, reverse=True)


def test_resumes_an_interrupted_run_exactly(tmp_path):
    settings = CemSettings(population=8, elites=2, iterations=6, seed=1)
    start = {"a": 1e-3, "b": 0.5, "c": 0.0}
    whole = cem_minimize(quadratic, RANGES, start, settings)

    calls = []

    def dies_after_three_batches(candidates):
        if len(calls) == 3:
            raise KeyboardInterrupt
        calls.append(len(candidates))
        return quadratic(candidates)

    path = tmp_path / "evaluations.jsonl"
    with pytest.raises(KeyboardInterrupt):
        cem_minimize(dies_after_three_batches, RANGES, start, settings, EvaluationCache(path))
    with path.open("a") as out:  # a line cut off by the kill
        out.write('{"iteration": 3, "ind')
    fresh = []

    def counted(candidates):
        fresh.append(len(candidates))
        return quadratic(candidates)

    resumed = cem_minimize(counted, RANGES, start, settings, EvaluationCache(path))
    assert resumed.best == whole.best
    assert resumed.best_cost == whole.best_cost
    assert resumed.cached == 3 * 8
    assert sum(fresh) == resumed.evaluations - 3 * 8  # the rest of the CEM and the polish
    assert len([json.loads(x) for x in path.read_text().splitlines()[:24]]) == 24


@pytest.mark.parametrize(
    ("low", "high", "log", "message"),
    [(1.0, 1.0, True, "LOW < HIGH"), (0.0, 1.0, True, "LOW > 0"), (2.0, 1.0, False, "LOW < HIGH")],
)
def test_bad_ranges_name_the_key(low, high, log, message):
    with pytest.raises(ValueError, match=f"range of k is .*{message}"):
        ParamRange("k", low, high, log)


def test_bad_settings_are_refused():
    with pytest.raises(ValueError, match="elites is 8"):
        CemSettings(population=8, elites=8)
    with pytest.raises(ValueError, match="population is 1"):
        CemSettings(population=1, elites=1)
