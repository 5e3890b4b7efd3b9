"""The planner protocol: every planner declares what it is (``specs``) and takes a termination condition;
the swarm planners share one template (a run stopped after k iterations is the first k of a longer run)."""

from __future__ import annotations

import dataclasses
import threading

import numpy as np
import pytest

from conftest import small_spec
from uavgso.errors import PlanningError
from uavgso.pipeline import planner_for, solve
from uavgso.planners import make_planner
from uavgso.planners.base import PLANNERS, PlannerSpecs, Termination, planner_class
from uavgso.problem import build_problem

SWARMS = ("mgso", "pso", "iba", "bbo")
EXACT = ("dijkstra", "optimal")
SITE = ("anyangle",)  # deterministic, one search; its memory is in the site problem's estimate


@pytest.fixture(scope="module")
def walled():
    wall = [{"type": "box", "min": [2, 0, 0], "max": [2.5, 3.5, 3]}]
    return build_problem(small_spec(wall, step=0.5))


def test_every_planner_declares_its_specs():
    assert set(PLANNERS) == set(SWARMS + EXACT + SITE)
    for name in PLANNERS:
        specs = planner_class(name).specs
        assert isinstance(specs, PlannerSpecs)
        assert specs.stochastic == specs.iterative == (name in SWARMS)
        assert (specs.bytes_per_point > 0) == (name in EXACT)  # the exact searches' per-point state arrays
        if specs.params is None:
            assert specs.param_names == frozenset()
        else:
            assert specs.param_names == {f.name for f in dataclasses.fields(specs.params)}
        # an iterative planner takes an iteration budget, a stochastic one a population
        assert ("iterations" in specs.param_names) == specs.iterative
        assert ("population" in specs.param_names) == specs.stochastic


def test_working_set_is_per_member_for_swarms_and_per_point_for_exact_searches(walled):
    for name in SWARMS:
        small = make_planner(name, population=5).working_set_bytes(walled)
        assert 0 < small < make_planner(name, population=50).working_set_bytes(walled)
    for name in EXACT:
        assert make_planner(name).working_set_bytes(walled) == 0.0


@pytest.mark.parametrize("name", SWARMS)
def test_an_iteration_limit_cuts_the_same_run_short(walled, name):
    planner = make_planner(name, population=8, iterations=6)
    full = planner.solve(walled, np.random.default_rng(11))
    short = planner.solve(walled, np.random.default_rng(11), Termination(iterations=3))
    assert len(full.history) == 6 and len(short.history) == 3
    assert short.history == full.history[:3]
    assert short.evaluations == 8 * (3 + 1) and full.evaluations == 8 * (6 + 1)
    again = planner.solve(walled, np.random.default_rng(11), Termination())  # default: the parameter's 6
    assert again.history == full.history and np.array_equal(again.path_idx, full.path_idx)


@pytest.mark.parametrize("name", SWARMS)
def test_a_cancel_or_a_spent_time_budget_stops_before_the_first_iteration(walled, name):
    planner = make_planner(name, population=6, iterations=5)
    cancel = threading.Event()
    cancel.set()
    for until in (Termination(cancel=cancel), Termination(time_s=0.0)):
        r = planner.solve(walled, np.random.default_rng(2), until)
        assert r.history == () and r.evaluations == 6  # the initial population only
        assert r.path_idx[0].tolist() == list(walled.start_idx)


def test_a_time_budget_ends_a_run_whose_iterations_would_not(walled):
    planner = make_planner("mgso", population=6, iterations=10**9)
    r = planner.solve(walled, np.random.default_rng(0), Termination(time_s=0.3))
    assert 0 < len(r.history) < 10**9 and r.reached


@pytest.mark.parametrize("name", EXACT)
def test_an_exact_search_runs_to_completion_unless_cancelled_first(walled, name):
    planner = make_planner(name)
    done = planner.solve(walled, np.random.default_rng(0), Termination(time_s=0.0))
    assert done.reached and done.history == (done.cost.total,)
    cancel = threading.Event()
    cancel.set()
    with pytest.raises(PlanningError, match="cancelled"):
        planner.solve(walled, np.random.default_rng(0), Termination(cancel=cancel))


def test_the_pipeline_passes_the_condition_on(map1, map1_problem):
    r = solve(map1, "mgso", 3, map1_problem, until=Termination(iterations=2), population=5, iterations=10)
    assert len(r.history) == 2 and r.seed == 3
    assert planner_for(map1, "mgso", iterations=10).params.iterations == 10


@pytest.mark.parametrize("bad", [{"iterations": -1}, {"time_s": -0.5}, {"time_s": float("nan")}])
def test_termination_refuses_negative_budgets(bad):
    with pytest.raises(ValueError):
        Termination(**bad)
