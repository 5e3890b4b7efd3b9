"""The exact planner: the reference optima of docs/algorithm.md, an independent reference search, and path validity."""

from __future__ import annotations

import dataclasses
import math
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest
from scipy import ndimage
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra as csgraph_dijkstra

from uavgso.cost import CostWeights, path_cost
from uavgso.errors import PlanningError, UsageError
from uavgso.geometry import World
from uavgso.grid import VoxelGrid
from uavgso.planners.base import make_planner
from uavgso.planners.optimal import OptimalPlanner, edge_costs, solve_exact
from uavgso.problem import PlanningProblem, build_problem
from uavgso.spec import GridSpec
from uavgso.mission_file import load_mission

MISSIONS = Path(__file__).resolve().parents[1] / "missions"


@lru_cache(maxsize=None)
def mission_problem(name: str, step: float | None = None) -> PlanningProblem:
    """A mission's problem, optionally at another (uniform) grid step."""
    spec = load_mission(MISSIONS / f"{name}.yaml")
    if step is not None:
        spec = spec.model_copy(update={"grid": GridSpec(step_m=step)})
    return build_problem(spec)


def with_weights(problem: PlanningProblem, **changes: float | bool) -> PlanningProblem:
    return dataclasses.replace(problem, weights=dataclasses.replace(problem.weights, **changes))


def random_problem(seed: int, shape: tuple[int, int, int] = (7, 6, 4), density: float = 0.3,
                   step: tuple[float, float, float] = (1.0, 1.0, 1.0), weights: CostWeights = CostWeights(),
                   threat_density: float = 0.0) -> PlanningProblem:
    """A synthetic problem: random blocked cells, start and goal in opposite corners, connected."""
    rng = np.random.default_rng(seed)
    while True:
        blocked = rng.random(shape) < density
        threat = rng.random(shape) < threat_density
        s = np.zeros(3, np.int64)
        g = np.array(shape, np.int64) - 1
        blocked[tuple(s)] = blocked[tuple(g)] = False
        labels, _ = ndimage.label(~blocked)
        if labels[tuple(s)] == labels[tuple(g)]:
            break
    step_a = np.array(step, float)
    hi = (g * step_a).astype(float)
    world = World((), (), (), np.zeros(3), hi, 0.0)
    grid = VoxelGrid(np.zeros(3), step_a, blocked, threat)
    return PlanningProblem(f"random-{seed}", world, grid, np.zeros(3), hi, s, g, weights)


def reference_optimum(problem: PlanningProblem) -> float:
    """The optimum by scipy's Dijkstra over (cell, signed heading) states, built independently with numpy.

    7 headings per cell: the 6 signed directions of the last move, and "no move yet"; a turn is a change of
    axis (reversals are parallel, hence no turn, as in uavgso.cost).
    """
    g, w = problem.grid, problem.weights
    shape, n = g.shape, g.n_points
    free = ~g.blocked.ravel()
    thr = g.threat.ravel().astype(float)
    idx = np.arange(n).reshape(shape)
    rows, cols, vals = [], [], []
    for d in range(6):
        axis, sign = divmod(d, 2)
        sign = 1 if sign == 0 else -1
        src = np.take(idx, range(0, shape[axis] - 1) if sign > 0 else range(1, shape[axis]), axis=axis).ravel()
        dst = np.take(idx, range(1, shape[axis]) if sign > 0 else range(0, shape[axis] - 1), axis=axis).ravel()
        ok = free[src] & free[dst]
        src, dst = src[ok], dst[ok]
        fuel = w.k1 * (1.0 if w.fuel_nodes else g.step[axis])
        move = fuel + w.k_threat * 0.5 * g.step[axis] * (thr[src] + thr[dst])
        for h in range(7):
            turn = 0.0 if h == 6 or h // 2 == axis else w.k2
            rows.append(src * 7 + h)
            cols.append(dst * 7 + d)
            vals.append(move + turn)
    m = csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(7 * n, 7 * n))
    dist = csgraph_dijkstra(m, indices=problem.start_flat * 7 + 6)
    start_node = w.k1 if w.fuel_nodes else 0.0  # nodes mode counts the start node too
    return float(dist[problem.goal_flat * 7: problem.goal_flat * 7 + 6].min()) + start_node


def assert_valid_path(problem: PlanningProblem, path_idx: np.ndarray) -> None:
    """Starts at the start, ends at the goal, unit 6-connected moves between free cells."""
    assert np.array_equal(path_idx[0], problem.start_idx)
    assert np.array_equal(path_idx[-1], problem.goal_idx)
    steps = np.abs(np.diff(path_idx, axis=0))
    assert np.all(steps.sum(axis=1) == 1)
    assert not problem.grid.blocked[tuple(path_idx.T)].any()


def random_walk_path(problem: PlanningProblem, rng: np.random.Generator, keep: float) -> np.ndarray:
    """A loop-erased random walk start -> goal (flat cells); ``keep`` is the chance to repeat the last move."""
    g = problem.grid
    moves = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]])
    cur, last = problem.start_idx.copy(), -1
    walk = [tuple(cur)]
    while tuple(cur) != tuple(problem.goal_idx):
        options = [k for k in range(6) if g.is_free(cur + moves[k])]
        k = last if last in options and rng.random() < keep else int(rng.choice(options))
        cur, last = cur + moves[k], k
        if tuple(cur) in walk:
            walk = walk[: walk.index(tuple(cur)) + 1]
        else:
            walk.append(tuple(cur))
    return np.ravel_multi_index(np.array(walk).T, g.shape)


@pytest.mark.parametrize(("step", "total", "length", "turns"),
                         [(0.5, 36.0, 30.0, 6), (0.25, 34.0, 29.0, 5), (0.1, 33.4, 28.4, 5)])
def test_map1_reference_optimum(step: float, total: float, length: float, turns: int) -> None:
    res = OptimalPlanner().solve(mission_problem("map1", step), np.random.default_rng(0))
    assert res.reached
    assert res.cost.total == pytest.approx(total, abs=1e-9)
    assert res.cost.length_m == pytest.approx(length, abs=1e-9)
    assert res.cost.turns == turns


@pytest.mark.parametrize(("name", "total"), [("map2", 45.0), ("map3", 35.0)])
def test_maps_2_3_reference_optimum(name: str, total: float) -> None:
    assert OptimalPlanner().solve(mission_problem(name, 0.25)).cost.total == pytest.approx(total, abs=1e-9)


@pytest.mark.parametrize(("name", "notes_value"),
                         [("map1-paper-profile", 271), ("map2-paper-profile", 241), ("map3-paper-profile", 277)])
def test_paper_profile_optimum(name: str, notes_value: int) -> None:
    # docs/algorithm.md ("Reference optima") counts path nodes, the start included, as uavgso.cost does in nodes mode.
    res = OptimalPlanner().solve(mission_problem(name))
    assert res.cost.total == pytest.approx(notes_value, abs=1e-9)
    assert res.cost.fuel == len(res.path)


@pytest.mark.parametrize(("name", "step"), [("map1", 0.25), ("map2-fig7", 0.25), ("threats2d", None),
                                            ("map3-paper-profile", None)])
def test_result_contract(name: str, step: float | None) -> None:
    problem = mission_problem(name, step)
    res = OptimalPlanner().solve(problem)
    assert (res.planner, res.variant, res.params) == ("optimal", "exact", {})
    assert res.evaluations > 0 and len(res.history) == 1
    g = problem.grid
    flat = np.ravel_multi_index(res.path_idx.T, g.shape)
    again = path_cost(flat, g.shape, g.step, problem.goal_idx, problem.weights, g.threat.ravel())
    assert res.history[0] == pytest.approx(again.total, rel=1e-12)
    assert res.cost.total == pytest.approx(again.total, rel=1e-12)
    assert_valid_path(problem, res.path_idx)


def test_astar_settles_fewer_states_than_dijkstra_at_equal_cost() -> None:
    problem = mission_problem("map3", 0.25)
    a, d = solve_exact(problem), solve_exact(problem, astar=False)
    assert a.cost == pytest.approx(d.cost, abs=1e-9)
    assert a.settled < d.settled


WEIGHTS = [CostWeights(), CostWeights(k2=0.0), CostWeights(k2=4.0), CostWeights(k1=2.0, k2=math.pi),
           CostWeights(fuel_nodes=True), CostWeights(k2=0.5, k_threat=3.0)]
STEPS = [(1.0, 1.0, 1.0), (0.1, 0.1, 0.5), (0.3, 0.7, 0.2)]


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("weights", WEIGHTS, ids=lambda w: f"k1={w.k1},k2={w.k2:.3g},kt={w.k_threat},n={w.fuel_nodes}")
def test_matches_independent_reference_on_random_maps(seed: int, weights: CostWeights) -> None:
    problem = random_problem(seed, step=STEPS[seed % 3], weights=weights, threat_density=0.3)
    res = OptimalPlanner().solve(problem)
    assert_valid_path(problem, res.path_idx)
    assert res.cost.total == pytest.approx(reference_optimum(problem), rel=1e-12)
    assert res.history[0] == pytest.approx(res.cost.total, rel=1e-12)
    start_node = weights.k1 if weights.fuel_nodes else 0.0  # the search counts moves, the cost nodes
    assert solve_exact(problem, astar=False).cost + start_node == pytest.approx(res.cost.total, rel=1e-12)


@pytest.mark.parametrize("seed", range(8))
def test_no_constructed_path_beats_the_optimum(seed: int) -> None:
    problem = random_problem(100 + seed, shape=(8, 7, 3), density=0.25, threat_density=0.2 * (seed % 2),
                             weights=CostWeights(k2=1.0 + seed % 3))
    best = OptimalPlanner().solve(problem).cost.total
    g = problem.grid
    rng = np.random.default_rng(seed)
    for keep in (0.0, 0.7, 0.95):
        for _ in range(10):
            walk = random_walk_path(problem, rng, keep)
            c = path_cost(walk, g.shape, g.step, problem.goal_idx, problem.weights, g.threat.ravel())
            assert best <= c.total + 1e-9
    for tie_break in ("first", "fewest_turns", "random"):
        other = make_planner("dijkstra", tie_break=tie_break).solve(problem, np.random.default_rng(seed))
        assert best <= other.cost.total + 1e-9


def test_exact_integer_costs_when_the_components_share_a_unit() -> None:
    step = np.array([0.1, 0.1, 0.5])
    c = edge_costs(CostWeights(), step, 1000)
    assert c.exact and c.unit == pytest.approx(0.1)
    assert c.fuel.tolist() == [1, 1, 5] and c.threat_end.tolist() == [5, 5, 25] and c.turn == 10
    assert not edge_costs(CostWeights(k2=math.pi), step, 1000).exact


def test_threat_costs_steer_the_optimum_around_the_circles() -> None:
    problem = mission_problem("threats2d")
    aware = OptimalPlanner().solve(problem)
    blind = OptimalPlanner().solve(with_weights(problem, k_threat=0.0))
    length_only = make_planner("dijkstra").solve(with_weights(problem, k_threat=0.0))
    assert aware.cost.threat < blind.cost.threat
    assert aware.cost.threat < length_only.cost.threat
    assert not np.array_equal(aware.path_idx, blind.path_idx)


def test_start_equal_to_goal_is_a_one_point_path() -> None:
    p = random_problem(3)
    p = dataclasses.replace(p, goal=p.start, goal_idx=p.start_idx)
    res = OptimalPlanner().solve(p)
    assert res.reached and res.path_idx.shape == (1, 3) and res.cost.total == 0.0


def test_registry_builds_it_and_rejects_parameters() -> None:
    assert isinstance(make_planner("optimal"), OptimalPlanner)
    with pytest.raises(UsageError):
        make_planner("optimal", heuristic=False)


def test_unreachable_goal_raises_planning_error() -> None:
    p = random_problem(5, density=0.0)
    blocked = p.grid.blocked.copy()
    blocked[3, :, :] = True  # a wall across x
    p = dataclasses.replace(p, grid=dataclasses.replace(p.grid, blocked=blocked))
    for planner in (OptimalPlanner(), make_planner("dijkstra"), make_planner("dijkstra", tie_break="fewest_turns")):
        with pytest.raises(PlanningError):
            planner.solve(p, np.random.default_rng(0))
