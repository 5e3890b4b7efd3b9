"""Honest ends (issue 11): a grid path runs from the mission's own start to its own goal where they lie off
the grid, with the legs counted in its cost; a path that stops short reports the true distance to the goal."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import small_spec

from uavgso.pipeline import planner_for, problem_for, run_pipeline, solve
from uavgso.scenarios import generate


def test_large_scenario_seed_0_ends_at_its_goal():
    spec = generate("large", 0)
    assert spec.goal[2] == 14.55  # off the 1 m grid
    problem = problem_for(spec, "optimal")
    raw = planner_for(spec, "optimal").solve(problem, np.random.default_rng(0))
    r = solve(spec, "optimal", 0, problem)
    assert np.allclose(raw.path[-1], [195, 195, 15]) and raw.cost.end == 0  # what the planner itself returns
    assert r.reached and r.cost.end == 0 and np.allclose(r.path[-1], spec.goal)
    assert r.cost.length_m == pytest.approx(raw.cost.length_m + 0.45)
    assert r.cost.total == pytest.approx(raw.cost.total + 0.45 * spec.cost.k1)  # a vertical leg: no new turn
    assert problem.world.path_free(r.path)


def test_start_and_goal_off_the_grid_are_the_path_s_ends():
    spec = small_spec(start=(0.2, 0.1, 0.3), goal=(4.9, 4.6, 2.8), planner={"algorithm": "dijkstra"})
    problem = problem_for(spec)
    raw = planner_for(spec).solve(problem, np.random.default_rng(0))
    r = solve(spec, None, 0, problem)
    assert np.allclose(r.path[0], spec.start) and np.allclose(r.path[-1], spec.goal)
    assert np.array_equal(r.path[1:-1], raw.path) and np.array_equal(r.path_idx, raw.path_idx)
    legs = np.linalg.norm(np.subtract(spec.start, raw.path[0])) + np.linalg.norm(np.subtract(spec.goal, raw.path[-1]))
    assert r.cost.fuel == pytest.approx(raw.cost.fuel + legs)
    assert raw.cost.turns < r.cost.turns <= raw.cost.turns + 2  # the diagonal legs bend from the grid moves
    assert run_pipeline(spec).waypoints[-1] == pytest.approx(spec.goal)


def test_a_path_that_stops_short_reports_the_true_distance(map1):
    spec = map1.model_copy(update={"goal": (2.1, 17.05, 3.1)}).with_planner(
        algorithm="mgso", population=2, iterations=0, variant="paper", nv_max=0, seed=4)
    r = solve(spec)
    assert not r.reached
    assert r.cost.end == pytest.approx(float(np.linalg.norm(np.subtract(spec.goal, r.path[-1]))))
    assert np.allclose(r.path[0], spec.start)  # the start is on the grid, the path unchanged there


def test_paths_between_grid_points_are_unchanged(map1, map1_problem):
    raw = planner_for(map1, "optimal").solve(map1_problem, np.random.default_rng(0))
    r = solve(map1, "optimal", 0, map1_problem)
    assert np.array_equal(r.path, raw.path) and r.cost == raw.cost
