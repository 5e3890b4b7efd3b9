"""Algorithm 4: turn points and line-of-sight pruning, on hand-made paths and grid staircases."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import shortest_path

from uavgso.errors import PlanningError
from uavgso.geometry import World
from uavgso.problem import PlanningProblem, build_problem
from uavgso.mission_file import load_mission, parse_mission
from uavgso.waypoints import extract_waypoints, prune_line_of_sight, turn_points

MISSIONS = Path(__file__).resolve().parents[1] / "missions"


def small_mission(obstacles: list[dict], *, start=(0.5, 0.5, 1.0), goal=(9.5, 9.5, 1.0),
                  lo=(0, 0, 0), hi=(10, 10, 2), step: float = 0.25) -> dict:
    return {"name": "t", "home": {"lat_deg": 47.0, "lon_deg": 8.0},
            "bounds": {"min": list(lo), "max": list(hi)}, "grid": {"step_m": step},
            "obstacles": obstacles, "start": list(start), "goal": list(goal)}


def small_world(obstacles: list[dict], **kw) -> World:
    return World.from_spec(parse_mission(small_mission(obstacles, **kw)))


def staircase_path(problem: PlanningProblem, rng: np.random.Generator) -> np.ndarray:
    """A random shortest 6-connected grid path start -> goal: a staircase with many turns."""
    blocked = problem.grid.blocked
    shape = blocked.shape
    flat = np.arange(blocked.size).reshape(shape)
    rows, cols = [], []
    for ax in range(3):
        a = np.take(flat, range(shape[ax] - 1), axis=ax).ravel()
        b = np.take(flat, range(1, shape[ax]), axis=ax).ravel()
        ok = ~blocked.ravel()[a] & ~blocked.ravel()[b]
        rows += [a[ok], b[ok]]
        cols += [b[ok], a[ok]]
    r, c = np.concatenate(rows), np.concatenate(cols)
    graph = coo_matrix((np.ones(len(r)), (r, c)), shape=(blocked.size, blocked.size)).tocsr()
    dist = shortest_path(graph, unweighted=True, indices=problem.goal_flat).reshape(shape)
    moves = np.vstack([np.eye(3, dtype=np.int64), -np.eye(3, dtype=np.int64)])
    cur = np.array(problem.start_idx)
    cells = [cur]
    while dist[tuple(cur)] > 0:
        nb = cur + moves
        nb = nb[np.all((nb >= 0) & (nb < shape), axis=1)]
        nb = nb[dist[tuple(nb.T)] == dist[tuple(cur)] - 1]
        cur = nb[rng.integers(len(nb))]
        cells.append(cur)
    return problem.grid.point(np.array(cells))


@pytest.fixture(scope="module", params=["map1", "map2", "map3"])
def paper_problem(request) -> PlanningProblem:
    return build_problem(load_mission(MISSIONS / f"{request.param}.yaml"))


def test_turn_points_of_a_staircase():
    path = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [2, 1, 0], [2, 2, 0], [3, 2, 0], [3, 2, 1], [3, 2, 2]],
                    float)
    expected = path[[0, 2, 4, 5, 7]]
    np.testing.assert_array_equal(turn_points(path), expected)


def test_turn_points_drop_duplicates_and_collinear_points():
    path = np.array([[0, 0, 0], [0, 0, 0], [0.5, 0, 0], [1, 0, 0], [1, 0, 0], [1, 1, 0]], float)
    np.testing.assert_array_equal(turn_points(path), [[0, 0, 0], [1, 0, 0], [1, 1, 0]])
    np.testing.assert_array_equal(turn_points(path[:1]), path[:1])
    np.testing.assert_array_equal(turn_points(path[:4]), [[0, 0, 0], [1, 0, 0]])


def test_turn_points_rejects_bad_shapes():
    with pytest.raises(ValueError):
        turn_points(np.zeros((3, 2)))
    with pytest.raises(ValueError):
        turn_points(np.zeros((0, 3)))


def test_staircase_in_free_space_prunes_to_a_straight_line():
    world = small_world([])
    steps = 0.25 * np.tile(np.eye(3)[[0, 1]], (8, 1))  # x, y, x, y, ... grid moves
    path = np.array([0.5, 0.5, 1.0]) + np.vstack([np.zeros(3), np.cumsum(steps, axis=0)])
    assert len(turn_points(path)) == len(path)  # every interior point turns
    np.testing.assert_array_equal(extract_waypoints(path, world), path[[0, -1]])


def test_pruning_keeps_the_detour_around_an_obstacle():
    world = small_world([{"type": "box", "min": [3, 0, 0], "max": [4, 6, 2]}])
    path = np.array([[1, 1, 1], [1, 7, 1], [6, 7, 1], [6, 1, 1]], float)
    dense = np.vstack([np.linspace(a, b, 25, endpoint=False) for a, b in zip(path[:-1], path[1:])] + [path[-1:]])
    assert not world.segments_free(path[0], path[-1])[0]
    wp = extract_waypoints(dense, world)
    assert len(wp) >= 3
    assert world.path_free(wp)
    np.testing.assert_array_equal(wp[[0, -1]], path[[0, -1]])
    # the detour passes above y = 6, where the obstacle ends
    assert np.max(wp[:, 1]) > 6.0


def test_pruning_is_greedy_farthest_visible_and_never_collides(paper_problem):
    world = paper_problem.world
    for seed in range(4):
        path = staircase_path(paper_problem, np.random.default_rng(seed))
        assert world.path_free(path)
        kept = turn_points(path)
        wp = extract_waypoints(path, world)
        assert world.path_free(wp)
        assert len(wp) < len(kept)
        idx = [int(np.flatnonzero(np.all(kept == w, axis=1))[0]) for w in wp]
        assert idx == sorted(idx) and idx[0] == 0 and idx[-1] == len(kept) - 1
        for i, j in zip(idx[:-1], idx[1:]):
            later = kept[j + 1:]
            if len(later):  # no later kept point is visible from the waypoint
                assert not np.any(world.segments_free(np.broadcast_to(kept[i], later.shape), later))


def test_start_and_goal_become_the_first_and_last_waypoints():
    spec = parse_mission(small_mission([{"type": "box", "min": [3, 0, 0], "max": [4, 6, 2]}],
                                       start=(1.1, 1.05, 1.1), goal=(6.05, 0.9, 0.95)))
    problem = build_problem(spec)
    path = staircase_path(problem, np.random.default_rng(0))
    assert not np.allclose(path[0], problem.start) and not np.allclose(path[-1], problem.goal)
    wp = extract_waypoints(path, problem.world, start=problem.start, goal=problem.goal)
    np.testing.assert_array_equal(wp[0], problem.start)
    np.testing.assert_array_equal(wp[-1], problem.goal)
    assert problem.world.path_free(wp)
    # an exact start equal to the path's first point is not repeated
    wp2 = extract_waypoints(path, problem.world, start=path[0], goal=path[-1])
    np.testing.assert_array_equal(wp2, extract_waypoints(path, problem.world))


def test_a_blocked_start_leg_or_a_colliding_path_raises():
    world = small_world([{"type": "box", "min": [3, 0, 0], "max": [4, 6, 2]}])
    through = np.array([[1, 1, 1], [6, 1, 1]], float)
    with pytest.raises(PlanningError):
        extract_waypoints(through, world)
    with pytest.raises(PlanningError):
        extract_waypoints(np.array([[6, 1, 1], [6, 7, 1]], float), world, start=np.array([1.0, 1.0, 1.0]))
    with pytest.raises(PlanningError):
        prune_line_of_sight(np.array([[3.5, 1, 1]]), world)


def test_touching_an_obstacle_face_is_a_collision():
    world = small_world([{"type": "box", "min": [3, 0, 0], "max": [4, 6, 2]}])
    graze = np.array([[1, 6, 1], [6, 6, 1]], float)  # runs along the top face y = 6
    with pytest.raises(PlanningError):
        extract_waypoints(graze, world)


def test_pruning_does_not_shortcut_through_soft_threats():
    """On the threat map a shortcut may not spend more metres inside threat areas than the path it replaces."""
    from pathlib import Path

    from uavgso.pipeline import solve
    from uavgso.problem import build_problem
    from uavgso.mission_file import load_mission

    spec = load_mission(Path(__file__).resolve().parent.parent / "missions" / "threats2d.yaml")
    problem = build_problem(spec)
    result = solve(spec, "optimal", problem=problem)
    wps = extract_waypoints(result.path, problem.world, start=problem.start, goal=problem.goal)
    world = problem.world
    along_path = world.threat_length(result.path[:-1], result.path[1:]).sum()
    along_wps = world.threat_length(wps[:-1], wps[1:]).sum()
    straight = world.threat_length(problem.start[None], problem.goal[None]).sum()
    assert straight > 1.0  # the straight line crosses a threat: pruning to it would be wrong
    assert along_wps <= along_path + 1e-9
