"""The length-only Dijkstra baseline: shortest length, tie-breaks, determinism, and the parameter contract."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra as csgraph_dijkstra
from test_optimal import assert_valid_path, mission_problem, random_problem, with_weights

from uavgso.cost import CostWeights
from uavgso.errors import UsageError
from uavgso.planners.base import make_planner
from uavgso.planners.dijkstra import TIE_BREAKS, DijkstraPlanner, Params
from uavgso.planners.optimal import OptimalPlanner
from uavgso.problem import PlanningProblem


def shortest_fuel(problem: PlanningProblem) -> float:
    """k1*fuel + k_threat*threat of the shortest path, by scipy's Dijkstra over the cell graph."""
    g, w = problem.grid, problem.weights
    free = ~g.blocked.ravel()
    thr = g.threat.ravel().astype(float)
    idx = np.arange(g.n_points).reshape(g.shape)
    rows, cols, vals = [], [], []
    for axis in range(3):
        a = np.take(idx, range(0, g.shape[axis] - 1), axis=axis).ravel()
        b = np.take(idx, range(1, g.shape[axis]), axis=axis).ravel()
        ok = free[a] & free[b]
        a, b = a[ok], b[ok]
        cost = w.k1 * (1.0 if w.fuel_nodes else g.step[axis]) + w.k_threat * 0.5 * g.step[axis] * (thr[a] + thr[b])
        rows += [a, b]
        cols += [b, a]
        vals += [cost, cost]
    m = csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                   shape=(g.n_points, g.n_points))
    start_node = w.k1 if w.fuel_nodes else 0.0  # nodes mode counts the start node too
    return float(csgraph_dijkstra(m, indices=problem.start_flat)[problem.goal_flat]) + start_node


def fuel_cost(res, w: CostWeights) -> float:
    return w.k1 * res.cost.fuel + w.k_threat * res.cost.threat


def solve_all(problem: PlanningProblem, seed: int = 0) -> dict:
    return {tb: make_planner("dijkstra", tie_break=tb).solve(problem, np.random.default_rng(seed))
            for tb in TIE_BREAKS}


RANDOM_CASES = [(seed, step, w) for seed in range(4)
                for step in [(1.0, 1.0, 1.0), (0.1, 0.1, 0.5), (0.3, 0.7, 0.2)]
                for w in [CostWeights(), CostWeights(fuel_nodes=True), CostWeights(k_threat=math.pi)]]


@pytest.mark.parametrize(("seed", "step", "weights"), RANDOM_CASES)
def test_every_tie_break_finds_a_shortest_path(seed: int, step: tuple, weights: CostWeights) -> None:
    problem = random_problem(seed, shape=(8, 7, 4), step=step, weights=weights, threat_density=0.3)
    ref = shortest_fuel(problem)
    opt = OptimalPlanner().solve(problem)
    results = solve_all(problem, seed)
    for res in results.values():
        assert_valid_path(problem, res.path_idx)
        assert fuel_cost(res, weights) == pytest.approx(ref, rel=1e-12)
        assert fuel_cost(res, weights) <= fuel_cost(opt, weights) + 1e-9
        assert res.cost.total >= opt.cost.total - 1e-9
    assert results["fewest_turns"].cost.turns == min(r.cost.turns for r in results.values())


@pytest.mark.parametrize("name", ["map1", "map2", "map3", "map2-fig7"])
def test_mission_maps_shortest_length_and_turn_order(name: str) -> None:
    problem = mission_problem(name, 0.25)
    opt = OptimalPlanner().solve(problem)
    results = solve_all(problem)
    lengths = {tb: r.cost.length_m for tb, r in results.items()}
    assert max(lengths.values()) == pytest.approx(min(lengths.values()), abs=1e-9)
    assert lengths["first"] == pytest.approx(shortest_fuel(problem), abs=1e-9)
    assert lengths["first"] <= opt.cost.length_m + 1e-9
    # docs/algorithm.md ("What the algorithm as written achieves"): ties to the fewest turns reach the optimum
    # on these maps; other tie-breaks do not.
    assert results["fewest_turns"].cost.total == pytest.approx(opt.cost.total, abs=1e-9)
    assert results["first"].cost.turns >= results["fewest_turns"].cost.turns
    assert results["random"].cost.turns > results["first"].cost.turns


def test_first_follows_the_fixed_neighbour_order_on_an_empty_grid() -> None:
    problem = random_problem(0, shape=(4, 4, 4), density=0.0)
    res = make_planner("dijkstra", tie_break="first").solve(problem)
    moves = np.diff(res.path_idx, axis=0)
    assert moves.tolist() == [[1, 0, 0]] * 3 + [[0, 1, 0]] * 3 + [[0, 0, 1]] * 3  # x, then y, then z


def test_random_is_deterministic_for_a_seed_and_varies_across_seeds() -> None:
    problem = mission_problem("map1", 0.25)
    planner = make_planner("dijkstra", tie_break="random")
    a = planner.solve(problem, np.random.default_rng(7))
    b = planner.solve(problem, np.random.default_rng(7))
    assert np.array_equal(a.path_idx, b.path_idx)
    others = [planner.solve(problem, np.random.default_rng(s)).path_idx for s in range(3)]
    assert any(not np.array_equal(a.path_idx, o) for o in others)


def test_first_and_fewest_turns_are_deterministic() -> None:
    problem = mission_problem("map3", 0.25)
    for tb in ("first", "fewest_turns"):
        planner = make_planner("dijkstra", tie_break=tb)
        p1 = planner.solve(problem, np.random.default_rng(1)).path_idx
        p2 = planner.solve(problem, np.random.default_rng(2)).path_idx
        assert np.array_equal(p1, p2)


def test_threat_term_keeps_the_baseline_out_of_the_circles() -> None:
    problem = mission_problem("threats2d")
    aware = make_planner("dijkstra").solve(problem)
    blind = make_planner("dijkstra").solve(with_weights(problem, k_threat=0.0))
    assert aware.cost.threat < blind.cost.threat
    assert aware.cost.length_m >= blind.cost.length_m - 1e-9


def test_result_contract() -> None:
    problem = mission_problem("map2", 0.5)
    for tb in TIE_BREAKS:
        res = make_planner("dijkstra", tie_break=tb).solve(problem, np.random.default_rng(0))
        assert (res.planner, res.variant, res.params) == ("dijkstra", tb, {"tie_break": tb})
        assert res.reached and res.evaluations > 0 and res.history == (res.cost.total,)


def test_parameters_are_validated() -> None:
    assert DijkstraPlanner().variant == "first" == Params().tie_break
    with pytest.raises(UsageError):
        make_planner("dijkstra", tie_break="shortest")
    with pytest.raises(UsageError):
        make_planner("dijkstra", order="xyz")
    with pytest.raises(UsageError):
        make_planner("dijkstra").solve(with_weights(mission_problem("map2", 0.5), k1=0.0))
    with pytest.raises(UsageError):
        make_planner("dijkstra", tie_break="random").solve(mission_problem("map2", 0.5), None)
