"""Path shortening and its compiled segment tests: never longer, always free by the reference test, exact
where the optimum is known, deterministic."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import MISSIONS
from test_waypoints import small_world, staircase_path
from uavgso.collide import Obstacles
from uavgso.geometry import World
from uavgso.problem import build_problem
from uavgso.scenarios import generate
from uavgso.shorten import polyline_length, shorten
from uavgso.mission_file import load_mission
from uavgso.waypoints import extract_waypoints

# A full-height wall x 4..6, y 0..7 between start and goal: the shortest way round is over its two corner
# edges at y = 7, a length known exactly.
WALL = [{"type": "box", "min": [4, 0, 0], "max": [6, 7, 2]}]
WALL_START, WALL_GOAL = np.array([1.0, 1.0, 1.0]), np.array([9.0, 1.0, 1.0])
WALL_SHORTEST = 2 * math.hypot(3.0, 6.0) + 2.0


def _segments(world: World, rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Random segments, a third of them ending on an obstacle's surface (the hard cases)."""
    lo, hi = world.bounds_lo - 0.5, world.bounds_hi + 0.5
    a = rng.uniform(lo, hi, (n, 3))
    b = a + rng.normal(size=(n, 3)) * rng.uniform(0.05, 10.0, (n, 1))
    for k in range(0, n, 3):
        s = world.inflated[k % len(world.inflated)]
        b[k] = np.clip(b[k], s.lo, s.hi)
        axis = k % 3
        b[k, axis] = (s.lo if k % 2 else s.hi)[axis]
    return a, b


@pytest.mark.parametrize("spec", [load_mission(MISSIONS / "map1.yaml"), generate("forest", 0)],
                         ids=["boxes", "cylinders"])
def test_kernels_agree_with_the_reference_and_never_call_a_hit_free(spec):
    world = World.from_spec(spec)
    a, b = _segments(world, np.random.default_rng(3), 6000)
    ref = world.segments_free(a, b)
    fast = Obstacles.from_world(world).segments_free(a, b)
    assert not np.any(fast & ~ref)  # conservative: free by the kernels is free by the reference
    assert np.mean(fast == ref) > 0.999  # and otherwise the same answers (grazing cases may differ)
    pts = a[:500]
    np.testing.assert_allclose(Obstacles.from_world(world, raw=True).distance(pts), world.clearance(pts), atol=1e-12)


def test_the_wall_detour_comes_within_a_thousandth_of_the_shortest_path():
    world = small_world(WALL, start=tuple(WALL_START), goal=tuple(WALL_GOAL), hi=(10, 10, 2))
    staircase = np.array([WALL_START, [1, 8, 1], [9, 8, 1], WALL_GOAL], float)  # free, 3 right angles
    out = shorten(staircase, world)
    assert WALL_SHORTEST <= polyline_length(out) <= 1.001 * WALL_SHORTEST
    assert world.path_free(out)
    np.testing.assert_array_equal(out[[0, -1]], staircase[[0, -1]])


def test_a_wrap_round_a_cylinder_comes_close_to_its_geodesic():
    r, d = 2.0, 6.0  # a pillar of radius r midway between start and goal 2 d apart, on their line
    world = small_world([{"type": "cylinder", "center": [10, 10], "radius_m": r, "z": [0, 4]}],
                        start=(10 - d, 10, 1), goal=(10 + d, 10, 1), hi=(20, 20, 4))
    around = np.array([[10 - d, 10, 1], [10 - d, 13, 1], [10 + d, 13, 1], [10 + d, 10, 1]], float)
    out = shorten(around, world)
    tangent = math.sqrt(d * d - r * r)
    geodesic = 2 * tangent + r * (math.pi - 2 * math.acos(r / d))
    assert geodesic <= polyline_length(out) <= geodesic * 1.002
    assert world.path_free(out)


@pytest.mark.parametrize("name", ["map1", "map2", "map3"])
def test_never_longer_always_free_and_deterministic(name):
    problem = build_problem(load_mission(MISSIONS / f"{name}.yaml"))
    for seed in range(3):
        path = staircase_path(problem, np.random.default_rng(seed))
        wp = extract_waypoints(path, problem.world, start=problem.start, goal=problem.goal)
        out = shorten(wp, problem.world)
        assert polyline_length(out) <= polyline_length(wp) + 1e-12
        assert problem.world.path_free(out)
        np.testing.assert_array_equal(out[[0, -1]], wp[[0, -1]])
        np.testing.assert_array_equal(out, shorten(wp, problem.world))
        # a second pass gains nothing worth a millimetre
        assert polyline_length(shorten(out, problem.world)) >= polyline_length(out) - 1e-3


def test_no_more_metres_inside_threat_areas():
    spec = load_mission(MISSIONS / "threats2d.yaml")
    problem = build_problem(spec)
    wp = extract_waypoints(staircase_path(problem, np.random.default_rng(0)), problem.world,
                           start=problem.start, goal=problem.goal)
    out = shorten(wp, problem.world)
    inside = lambda p: float(np.sum(problem.world.threat_length(p[:-1], p[1:])))  # noqa: E731
    assert inside(out) <= inside(wp) + 1e-6
    assert polyline_length(out) <= polyline_length(wp) and problem.world.path_free(out)


def test_short_inputs_come_back_as_they_are():
    world = small_world([])
    two = np.array([[1, 1, 1], [5, 5, 1]], float)
    np.testing.assert_array_equal(shorten(two, world), two)
    np.testing.assert_array_equal(shorten(np.vstack([two[:1], two]), world), two)
