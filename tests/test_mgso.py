"""mGSO and its path operators, step by step (Algorithms 1-3, eqs. 5-9, Cases 1-2)."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import small_spec
from uavgso.planners import make_planner
from uavgso.planners import paths as ops
from uavgso.planners.mgso import (choose_neighbour, movement_probabilities, neighbours, update_luciferin,
                                  update_ranges)
from uavgso.planners.swarm import SwarmContext
from uavgso.problem import build_problem


def is_valid_path(path, free, shape):
    if not np.all(free[path]):
        return False
    d = np.abs(np.diff(path))
    return bool(np.all(np.isin(d, [1, shape[2], shape[1] * shape[2]])))


@pytest.fixture(scope="module")
def walled():
    """A wall with one opening, so paths must detour and Algorithm 2 meets blocked viable moves."""
    wall = [{"type": "box", "min": [2, 0, 0], "max": [2.5, 3.5, 3]}]
    return build_problem(small_spec(wall, step=0.25))


def ctx_for(problem, seed=0, local_search=False):
    return SwarmContext(problem, np.random.default_rng(seed), local_search=local_search)


def test_luciferin_update_eq5():
    l = np.array([25.0, 25.0])
    out = update_luciferin(l, np.array([10.0, 20.0]), rho=0.4, gamma=0.6)
    assert np.allclose(out, [0.6 * 25 - 6.0, 0.6 * 25 - 12.0])
    assert out[0] > out[1]  # lower cost, brighter


def test_neighbour_set_and_probabilities_eq6_eq7():
    luc = np.array([1.0, 3.0, 2.0, 5.0])
    dist = np.array([[0, 1, 1, 9], [1, 0, 1, 1], [1, 1, 0, 1], [9, 1, 1, 0]], float)
    ranges = np.full(4, 2.0)
    nb = neighbours(0, dist, ranges, luc)
    assert nb.tolist() == [1, 2]  # 3 is brighter but out of range; 0 itself excluded
    assert np.allclose(movement_probabilities(0, nb, luc), [2 / 3, 1 / 3])
    rng = np.random.default_rng(0)
    picks = [choose_neighbour(0, nb, luc, rng) for _ in range(3000)]
    assert abs(picks.count(1) / 3000 - 2 / 3) < 0.03
    assert neighbours(3, dist, ranges, luc).size == 0  # the brightest has no better neighbour


def test_range_update_eq9():
    r = update_ranges(np.array([5.0, 5.0, 50.0, 0.2]), np.array([0, 10, 0, 10]), beta=0.5, n_t=5, r_s=50.2)
    assert np.allclose(r, [7.5, 2.5, 50.2, 0.0])


def test_loop_removal():
    mark = np.full(100, -1, np.int32)
    out = ops.remove_loops(np.array([1, 2, 3, 4, 2, 5, 6, 5, 7], np.int64), mark)
    assert out.tolist() == [1, 2, 5, 7]
    assert (mark == -1).all()


def test_random_walk_and_guided_walk(walled):
    ctx = ctx_for(walled)
    p1 = ops.random_walk(ctx.free, ctx.shape, ctx.start, ctx.goal, 400, ctx.rng, ctx.mark)
    assert p1[0] == ctx.start and is_valid_path(p1, ctx.free, ctx.shape) and len(set(p1)) == len(p1)
    arrived = 0
    for _ in range(30):
        p = ctx.walk(ctx.start, ctx.goal)
        assert p[0] == ctx.start and is_valid_path(p, ctx.free, ctx.shape) and len(set(p)) == len(p)
        arrived += p[-1] == ctx.goal
    assert arrived > 0
    # without obstacles in the way, every step is viable: a Manhattan-shortest path
    open_problem = build_problem(small_spec(step=0.5))
    octx = ctx_for(open_problem)
    p = octx.walk(octx.start, octx.goal)
    assert p[-1] == octx.goal and len(p) - 1 == sum(np.abs(open_problem.goal_idx - open_problem.start_idx))


def test_sliding_walk_gets_around_a_wide_wall():
    """Algorithm 2 as written rarely gets round a wall wider than its random steps; sliding along it does."""
    wall = [{"type": "box", "min": [2, 0.5, 0], "max": [2.5, 9.5, 3]}]
    problem = build_problem(small_spec(wall, step=0.25, bounds=((0, 0, 0), (5, 10, 3)), start=(0, 5, 1),
                                       goal=(5, 5, 1)))
    ctx = ctx_for(problem, seed=2)
    arrived = {}
    for slide in (False, True):
        ctx.slide = slide
        paths = [ctx.walk(ctx.start, ctx.goal) for _ in range(40)]
        for p in paths:
            assert p[0] == ctx.start and is_valid_path(p, ctx.free, ctx.shape)
        arrived[slide] = sum(p[-1] == ctx.goal for p in paths)
    assert arrived[True] > 2 * arrived[False] and arrived[True] >= 20


def test_crossover_with_common_point_copies_neighbour_segment(walled):
    ctx = ctx_for(walled, seed=3)
    pi = ctx.walk(ctx.start, ctx.goal)
    pj = ctx.walk(ctx.start, ctx.goal)
    common = set(pi[1:-1]) & set(pj[1:-1])
    assert common, "two paths from the same start through one opening share cells"
    for _ in range(20):
        new = ops.crossover(pi, pj, ctx.free, ctx.shape, ctx.start, ctx.goal, 100, 0.0, False, 10, ctx.rng, ctx.mark)
        assert new[0] == ctx.start and is_valid_path(new, ctx.free, ctx.shape) and len(set(new)) == len(new)
        # the new path leaves i at a common cell and follows j for at least one cell after it
        shared = [k for k in range(1, len(new) - 1) if new[k] in common]
        assert shared
    assert (ctx.mark == -1).all()


def test_crossover_without_common_point_connects_two_random_points():
    problem = build_problem(small_spec(step=0.5))
    ctx = ctx_for(problem)
    sx = problem.grid.shape
    # two disjoint paths: along x first vs along y first (only start and goal shared)
    def cells(order):
        cur = np.array(problem.start_idx)
        out = [cur.copy()]
        for ax in order:
            while cur[ax] != problem.goal_idx[ax]:
                cur[ax] += 1
                out.append(cur.copy())
        return np.ravel_multi_index(np.array(out).T, sx).astype(np.int64)
    pi, pj = cells([0, 1, 2]), cells([2, 1, 0])
    assert set(pi[1:-1]).isdisjoint(pj[1:-1])
    new = ops.crossover(pi, pj, ctx.free, ctx.shape, ctx.start, ctx.goal, 100, 0.0, False, 10, ctx.rng, ctx.mark)
    assert new[0] == ctx.start and new[-1] == ctx.goal and is_valid_path(new, ctx.free, ctx.shape)
    assert not np.array_equal(new, pi)


def test_mutation_goes_through_a_random_free_cell(walled):
    ctx = ctx_for(walled, seed=5)
    pi = ctx.walk(ctx.start, ctx.goal)
    outs = [ops.mutate(pi, ctx.free, ctx.shape, ctx.goal, 100, 0.0, False, 10, ctx.rng, ctx.mark) for _ in range(10)]
    for new in outs:
        assert new[0] == ctx.start and is_valid_path(new, ctx.free, ctx.shape)
    assert len({tuple(o) for o in outs}) > 1  # random


def test_straighten_never_worsens_and_keeps_ends(walled):
    ctx = ctx_for(walled, seed=1)
    from uavgso.cost import cost_terms
    for _ in range(20):
        p = ctx.walk(ctx.start, ctx.goal)
        s = ops.straighten(p, ctx.free, ctx.shape, ctx.step, ctx.weights, ctx.threat, True)
        assert s[0] == p[0] and s[-1] == p[-1] and is_valid_path(s, ctx.free, ctx.shape)
        c0 = cost_terms(p, ctx.shape, ctx.step, ctx.goal_idx, ctx.weights, ctx.threat)[0]
        c1 = cost_terms(s, ctx.shape, ctx.step, ctx.goal_idx, ctx.weights, ctx.threat)[0]
        assert c1 <= c0 + 1e-9


def test_hausdorff_matrix_matches_brute_force():
    rng = np.random.default_rng(2)
    sets = [rng.uniform(0, 10, (rng.integers(1, 30), 3)) for _ in range(5)]
    offsets = np.concatenate([[0], np.cumsum([len(s) for s in sets])]).astype(np.int64)
    d = ops.hausdorff_matrix(np.concatenate(sets), offsets, np.where(np.eye(5) > 0, 0.0, -1.0))
    for i in range(5):
        for j in range(5):
            dd = np.linalg.norm(sets[i][:, None] - sets[j][None], axis=2)
            assert d[i, j] == pytest.approx(max(dd.min(1).max(), dd.min(0).max()))


@pytest.mark.parametrize("variant", ["default", "paper"])
def test_mgso_runs_are_deterministic_valid_and_named(walled, variant):
    planner = make_planner("mgso", population=8, iterations=6, variant=variant)
    a = planner.solve(walled, np.random.default_rng(7))
    b = planner.solve(walled, np.random.default_rng(7))
    assert np.array_equal(a.path_idx, b.path_idx) and a.history == b.history
    assert a.variant == variant and a.planner == "mgso"
    assert a.evaluations == 8 * 7
    assert len(a.history) == 6 and all(x >= y for x, y in zip(a.history, a.history[1:]))
    assert a.cost.total == pytest.approx(a.history[-1])
    assert walled.world.path_free(a.path)
    assert np.array_equal(a.path_idx[0], walled.start_idx)


def test_default_variant_reaches_optimum_neighbourhood_on_map1(map1_problem):
    r = make_planner("mgso", population=25, iterations=40).solve(map1_problem, np.random.default_rng(1))
    assert r.reached and r.cost.total <= 34.0 * 1.05  # exact optimum 34.0 (docs/algorithm.md, "Reference optima")
    assert map1_problem.world.path_free(r.path)


def test_unknown_planner_parameter_is_named():
    from uavgso.errors import UsageError
    with pytest.raises(UsageError, match="planner.rhoo"):
        make_planner("mgso", rhoo=0.3)
    with pytest.raises(UsageError, match="variant"):
        make_planner("mgso", variant="fast")
