"""The paper's Dijkstra baseline: the shortest grid path by fuel alone, turns counted afterwards.

Source: Dijkstra, "A note on two problems in connexion with graphs", Numerische Mathematik 1 (1959). The
paper's Dijkstra evidently minimised length only (mGSO beats it in the paper's Table 5, impossible for an
exact optimum of the same cost; docs/algorithm.md, "Baselines, fairly"). So this planner minimises
k1*C_fuel + k_threat*C_threat over 6-connected paths, ignores k2 while searching, and reports the full
shared cost (``uavgso.cost``) of the path it finds. ``optimal`` is the turn-aware exact optimum.

Many paths share the shortest length, and their turn counts differ a lot, so the tie-break is a parameter:

``tie_break`` (the variant name):
- ``"first"`` (default): classic Dijkstra. Cells are expanded in order of distance, equal distances first
  in, first out; neighbours are relaxed in the fixed order +x, -x, +y, -y, +z, -z, and a cell keeps the first
  predecessor that gave its distance (strict improvement only). Default because it is the textbook
  algorithm, the plain reading of the paper's baseline (which names no tie-break), deterministic and free
  of extra state. On an empty grid it flies all x moves, then y, then z.
- ``"fewest_turns"``: the lexicographic minimum of (fuel cost, turns), by Dijkstra over (cell, axis) states
  as in ``optimal``; among the shortest paths, one with the fewest turns.
- ``"random"``: walking back from the goal, each step picks uniformly at random (``rng`` of ``solve``) among
  the neighbours that lie on some shortest path to the current cell. Deterministic for a given seed.

Measured cost / optimum at step 0.25 on Maps 1 / 2 / 3 (benchmarks/bench_optimal.py): first 1.088 / 1.022 /
1.114; fewest_turns 1.000 / 1.000 / 1.000; random (median of seeds 0-9) 1.90 / 1.89 / 1.89. On the paper
profile: first 1.007 / 1.004 / 1.007, random 1.18 / 1.12 / 1.20 (the paper's Dijkstra: about 1.14 / 1.06 /
1.12 of the optima in docs/algorithm.md, "Reference optima").

``evaluations`` counts settled cells (settled (cell, axis) states for ``fewest_turns``); ``history`` holds
the path's total cost. Distances are exact integers whenever the cost components are integer multiples of a
common unit (e.g. equal steps, or fuel counted in moves), so floating error never decides a tie. ``k1`` must
be positive.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np
from numba import njit

from ..errors import PlanningError, UsageError
from ..problem import PlanningProblem
from ._heap import CLOSED, heap_pop, heap_set, pred_path
from .base import PlannerSpecs, PlanResult, Termination, make_result, refuse_if_cancelled
from .optimal import BYTES_PER_POINT, edge_costs, turn_search

TIE_BREAKS = ("first", "fewest_turns", "random")


@njit(cache=True)
def cell_search(blocked, shape, fuel, threat_end, threat, start, goal):
    """Dijkstra over cells, stopped when the goal is settled; FIFO among equal distances.

    Returns (dist, pred, pos, settled): ``pos[c] == CLOSED`` marks the settled cells, whose ``dist`` is
    final; ``pred[c]`` is the first predecessor found (-1 for the start).
    """
    nx, ny, nz = shape[0], shape[1], shape[2]
    n = nx * ny * nz
    stride = np.array([ny * nz, nz, 1], np.int64)
    dist = np.empty(n, fuel.dtype)
    pred = np.full(n, -1, np.int64)
    kp = np.empty(n, fuel.dtype)
    ks = np.empty(n, np.int64)
    item = np.empty(n, np.int64)
    pos = np.full(n, -1, np.int64)
    dist[start] = fuel[0] * 0
    seq = 0
    size = heap_set(kp, ks, item, pos, 0, start, dist[start], seq)
    settled = 0
    while size > 0:
        cell, size = heap_pop(kp, ks, item, pos, size)
        settled += 1
        if cell == goal:
            break
        cx, cy, cz = cell // (ny * nz), (cell // nz) % ny, cell % nz
        here_threat = 1 if threat[cell] else 0
        for b in range(3):
            c_b = cx if b == 0 else (cy if b == 1 else cz)
            n_b = nx if b == 0 else (ny if b == 1 else nz)
            for sign in (1, -1):
                if c_b + sign < 0 or c_b + sign >= n_b:
                    continue
                nb = cell + sign * stride[b]
                if blocked[nb] or pos[nb] == CLOSED:
                    continue
                d = dist[cell] + fuel[b] + threat_end[b] * (here_threat + (1 if threat[nb] else 0))
                if pos[nb] >= 0 and d >= dist[nb]:
                    continue
                dist[nb] = d
                pred[nb] = cell
                seq += 1
                size = heap_set(kp, ks, item, pos, size, nb, d, seq)
    return dist, pred, pos, settled


@njit(cache=True)
def random_backtrack(blocked, shape, fuel, threat_end, threat, dist, pos, start, goal, uniforms, tol):
    """A shortest path built backwards from the goal, each predecessor drawn with ``uniforms[k]`` among the
    settled neighbours u with dist[u] + w(u, v) == dist[v] (within ``tol``; 0 for integer costs)."""
    nx, ny, nz = shape[0], shape[1], shape[2]
    stride = np.array([ny * nz, nz, 1], np.int64)
    rev = np.empty(uniforms.size + 1, np.int64)
    cands = np.empty(6, np.int64)
    v = goal
    rev[0] = v
    k = 0
    while v != start and k < uniforms.size:
        vx, vy, vz = v // (ny * nz), (v // nz) % ny, v % nz
        v_threat = 1 if threat[v] else 0
        m = 0
        for b in range(3):
            c_b = vx if b == 0 else (vy if b == 1 else vz)
            n_b = nx if b == 0 else (ny if b == 1 else nz)
            for sign in (1, -1):
                if c_b + sign < 0 or c_b + sign >= n_b:
                    continue
                u = v + sign * stride[b]
                if blocked[u] or pos[u] != CLOSED:
                    continue
                w = fuel[b] + threat_end[b] * (v_threat + (1 if threat[u] else 0))
                if abs(dist[u] + w - dist[v]) <= tol:
                    cands[m] = u
                    m += 1
        if m == 0:
            return np.empty(0, np.int64)  # unreachable: dist[v] > 0 has a shortest-path predecessor
        v = cands[min(int(uniforms[k] * m), m - 1)]
        k += 1
        rev[k] = v
    if v != start:
        return np.empty(0, np.int64)
    return rev[k::-1].copy()


@dataclass(frozen=True)
class Params:
    """``tie_break``: how equal-length paths are chosen; one of TIE_BREAKS (see the module docstring)."""

    tie_break: str = "first"

    def __post_init__(self) -> None:
        if self.tie_break not in TIE_BREAKS:
            raise ValueError(f"tie_break must be one of {', '.join(TIE_BREAKS)} (got {self.tie_break!r})")


class DijkstraPlanner:
    """Shortest path by fuel (+ threat) only; the variant names the tie-break."""

    name = "dijkstra"
    # the fewest_turns tie-break searches (cell, axis) states; the random one draws from the rng but, a
    # study of tie-breaks, is benchmarked once like the other exact searches
    specs = PlannerSpecs(stochastic=False, iterative=False, bytes_per_point=BYTES_PER_POINT, params=Params)

    def __init__(self, params: Params = Params()) -> None:
        self.params = params

    @property
    def variant(self) -> str:
        return self.params.tie_break

    def working_set_bytes(self, problem: PlanningProblem) -> float:
        return 0.0  # all per grid point (specs.bytes_per_point)

    def solve(self, problem: PlanningProblem, rng: np.random.Generator | None = None,
              until: Termination | None = None) -> PlanResult:
        started = time.perf_counter()
        refuse_if_cancelled(self, until)
        if problem.weights.k1 <= 0:
            raise UsageError("planner dijkstra: needs k1 > 0 (it minimises fuel)")
        g = problem.grid
        tb = self.params.tie_break
        c = edge_costs(problem.weights, g.step, 3 * g.n_points, turn_weight=0.0)
        blocked, threat = g.blocked.ravel(), g.threat.ravel()
        shape = np.array(g.shape, np.int64)
        start, goal = problem.start_flat, problem.goal_flat
        if tb == "fewest_turns":
            path, _, _, settled = turn_search(blocked, shape, c.fuel, c.threat_end, threat, c.turn, 1,
                                              np.zeros_like(c.fuel), c.turn, 0, start, goal)
        else:
            dist, pred, pos, settled = cell_search(blocked, shape, c.fuel, c.threat_end, threat, start, goal)
            if pos[goal] != CLOSED:
                path = np.empty(0, np.int64)
            elif tb == "first":
                path = pred_path(pred, start, goal)
            else:
                if rng is None:
                    raise UsageError("planner dijkstra: tie_break 'random' needs an rng")
                n_moves = int(dist[goal] // c.fuel.min()) + 2  # bound on the moves of any shortest path
                tol = 0 if c.exact else 1e-9 * max(1.0, float(dist[goal]))
                path = random_backtrack(blocked, shape, c.fuel, c.threat_end, threat, dist, pos, start, goal,
                                        rng.random(n_moves), tol)
        if path.size == 0:
            raise PlanningError(f"{problem.name}: the goal is unreachable from the start")
        res = make_result(self, problem, path, seed=None, evaluations=int(settled), history=[],
                          started=started, params=dataclasses.asdict(self.params))
        return dataclasses.replace(res, history=(res.cost.total,))
