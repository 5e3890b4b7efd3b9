"""The flight path stage: Lazy Theta* with exact line of sight, the shortest/planned/paper modes, the
standoff, determinism, and the pipeline that flies it."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import MISSIONS
from test_shorten import WALL, WALL_SHORTEST
from test_waypoints import small_mission
from uavgso.anyangle import any_angle_path
from uavgso.flightpath import flight_path
from uavgso.geometry import World
from uavgso.pipeline import problem_for, run_pipeline, solve
from uavgso.problem import build_problem
from uavgso.shorten import polyline_length
from uavgso.mission_file import load_mission, parse_mission
from uavgso.waypoints import extract_waypoints


@pytest.fixture(scope="module", params=["map1", "map2", "map3"])
def planned(request):
    spec = load_mission(MISSIONS / f"{request.param}.yaml")
    problem = problem_for(spec, "optimal")
    return spec, problem, solve(spec, "optimal", None, problem)


def test_lazy_theta_star_legs_are_free_and_no_longer_than_the_grid_waypoints(planned):
    spec, problem, result = planned
    found = any_angle_path(problem)
    assert problem.world.path_free(found.points)
    np.testing.assert_array_equal(found.points[[0, -1]], np.vstack([problem.start, problem.goal]))
    grid_wp = extract_waypoints(result.path, problem.world, start=problem.start, goal=problem.goal)
    assert polyline_length(found.points) < polyline_length(grid_wp)
    np.testing.assert_array_equal(found.points, any_angle_path(problem).points)  # deterministic


def test_lazy_theta_star_on_a_coarser_grid_still_finds_a_free_path(planned):
    _, problem, _ = planned
    coarse = any_angle_path(problem, max_points=problem.grid.n_points // 7)  # every 2nd point per axis
    assert problem.world.path_free(coarse.points)


@pytest.mark.parametrize("mode", ["shortest", "planned"])
def test_flight_paths_are_free_shorter_than_the_grid_and_keep_their_standoff(planned, mode):
    spec, problem, result = planned
    fp = flight_path(spec, problem, result, mode)
    grid_wp = extract_waypoints(result.path, problem.world, start=problem.start, goal=problem.goal)
    assert problem.world.path_free(fp.points)
    assert fp.length_m < polyline_length(grid_wp)
    assert fp.mode == mode and fp.source in ("any-angle", "planned", "grid")
    assert 0.0 < fp.standoff_m <= spec.flight.standoff_m
    # every leg keeps the standoff it reports (the world inflated by that much more is free along it)
    assert World.from_spec(spec, margin=problem.world.margin + fp.standoff_m * 0.999).path_free(fp.points)
    np.testing.assert_array_equal(fp.points, flight_path(spec, problem, result, mode).points)


def test_paper_mode_flies_algorithm_4_waypoints(planned):
    spec, problem, result = planned
    fp = flight_path(spec, problem, result, "paper")
    grid_wp = extract_waypoints(result.path, problem.world, start=problem.start, goal=problem.goal)
    np.testing.assert_array_equal(fp.points, grid_wp)
    assert fp.source == "grid" and fp.standoff_m == 0.0


def test_the_any_angle_route_beats_the_planners_way_round_the_wall():
    """Start and goal either side of a wall's end: the shortest way is round its corner edges, which a
    6-connected grid only approximates by a staircase."""
    data = small_mission(WALL, start=(1, 1, 1), goal=(9, 1, 1), hi=(10, 10, 2), step=0.5)
    data["flight"] = {"standoff_m": 0.0}
    spec = parse_mission(data)
    problem = build_problem(spec)
    result = solve(spec, "optimal", None, problem)
    fp = flight_path(spec, problem, result)
    assert WALL_SHORTEST <= fp.length_m <= 1.001 * WALL_SHORTEST


def test_a_passage_too_narrow_for_the_standoff_is_flown_with_a_quarter_of_it():
    # a wall across the map with a 0.6 m gap: a standoff of 0.5 m cannot pass, a quarter of it can
    walls = [{"type": "box", "min": [4, 0, 0], "max": [5, 4.7, 2]},
             {"type": "box", "min": [4, 5.3, 0], "max": [5, 10, 2]}]
    data = small_mission(walls, start=(1, 5, 1), goal=(9, 5, 1), hi=(10, 10, 2), step=0.1)
    data["flight"] = {"standoff_m": 0.5}
    spec = parse_mission(data)
    problem = build_problem(spec)
    fp = flight_path(spec, problem, solve(spec, "optimal", None, problem))
    assert fp.standoff_m == pytest.approx(0.125) and problem.world.path_free(fp.points)
    assert fp.length_m == pytest.approx(8.0, abs=1e-6)


def test_threat_maps_shorten_the_grid_waypoints():
    spec = load_mission(MISSIONS / "threats2d.yaml")
    problem = problem_for(spec, "optimal")
    result = solve(spec, "optimal", None, problem)
    fp = flight_path(spec, problem, result)
    grid_wp = extract_waypoints(result.path, problem.world, start=problem.start, goal=problem.goal)
    assert fp.source == "grid" and fp.length_m <= polyline_length(grid_wp) + 1e-12
    metres = lambda p: float(np.sum(problem.world.threat_length(p[:-1], p[1:])))  # noqa: E731
    assert metres(fp.points) <= metres(grid_wp) + 1e-6


def test_the_pipeline_flies_the_flight_path(planned):
    spec = planned[0]
    out = run_pipeline(spec, "optimal")
    np.testing.assert_array_equal(out.waypoints, out.flight.points)
    np.testing.assert_allclose(out.trajectory.waypoints, out.waypoints)
    assert out.trajectory.mode == "smooth"
    paper = run_pipeline(spec.model_copy(update={"flight": spec.flight.model_copy(
        update={"path": "paper", "trajectory": "paper"})}), "optimal")
    assert paper.trajectory.mode == "rest" and paper.flight.source == "grid"
    assert out.flight.length_m < paper.flight.length_m
