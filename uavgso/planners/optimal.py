"""The exact optimum of the paper's path cost over 6-connected grid paths: A* over (cell, heading) states.

Source: Dijkstra, "A note on two problems in connexion with graphs", Numerische Mathematik 1 (1959), with the
A* ordering of Hart, Nilsson and Raphael (1968), run on the turn-aware state expansion: a state is a grid
cell together with the heading of the move that entered it, so the turn term of the cost becomes an edge
cost. For the shared cost (``uavgso.cost``) a turn is an interior point where consecutive moves are not
parallel; a reversal (+x then -x) is parallel, so only the heading's **axis** matters, not its sign: the
states are (cell, axis), 3 per cell, plus the start with "no move yet". That halves the (cell, signed
direction) state space and is still exact: every state-graph path maps to a grid path of the same cost.

Edge from (c, a) along axis b to the neighbour c':
  k1 * step[b]  (or k1 when fuel counts moves)  +  k_threat * step[b]/2 * ([c in threat] + [c' in threat])
  +  k2 if b != a  (the first move from the start pays no turn).

Heuristic (consistent, so each state is settled once, at its optimal cost): k1 times the per-axis
step-weighted Manhattan distance to the goal, plus k2 times (the number of axes in which the goal still
differs, together with the current heading's axis, minus one): those axes must all be flown, and each
change between them is a turn. Threat costs are non-negative, so they never break it.

Costs are exact integers whenever every cost component is an integer multiple of a common unit (within a
relative 1e-9; e.g. 0.1 m steps with unit weights: unit 0.1), so floating error never decides an order;
otherwise float64.

The planner takes no parameters (``variant = "exact"``); ``rng`` is unused (the result is deterministic).
The cost term k3*C_end is zero: the path always reaches the goal. ``evaluations`` counts settled states,
``history`` holds the optimum's shared cost (``uavgso.cost``; in nodes mode the search's own count of
moves is one k1 lower, a constant that does not change the optimal path).
"""

from __future__ import annotations

import dataclasses

import time
from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import NDArray

from ..cost import CostWeights
from ..errors import PlanningError
from ..problem import PlanningProblem
from ._heap import CLOSED, heap_pop, heap_set
from .base import PlannerSpecs, PlanResult, Termination, make_result, refuse_if_cancelled

BYTES_PER_POINT = 3 * 56  # working set per grid point when every state is touched (for build_problem)
_MAX_UNITS = 1 << 40  # largest single cost component, in units, for the integer form
_MAX_DENOMINATOR = 1000  # the common unit is min(component) / q for some q <= this
_REL_TOL = 1e-9


@dataclass(frozen=True)
class EdgeCosts:
    """Per-axis cost components of one move, as int64 in multiples of ``unit`` or as float64 (unit 1).

    ``fuel[b]``: a move along axis b; ``threat_end[b]``: added for each end of that move in a threat cell;
    ``turn``: a change of axis.
    """

    fuel: NDArray
    threat_end: NDArray
    turn: int | float
    unit: float

    @property
    def exact(self) -> bool:
        return self.fuel.dtype == np.int64


def _common_unit(values: NDArray[np.float64], n_states: int) -> float | None:
    """A unit of which every value is an integer multiple (relative tolerance), or None."""
    pos = values[values > 0]
    if pos.size == 0:
        return 1.0
    vmin = float(pos.min())
    for q in range(1, _MAX_DENOMINATOR + 1):
        unit = vmin / q
        r = pos / unit
        if r.max() > _MAX_UNITS or r.max() * 8 * max(n_states, 1) > 2**62:
            return None
        if np.all(np.abs(r - np.rint(r)) <= _REL_TOL * r):
            return unit
    return None


def edge_costs(weights: CostWeights, step: NDArray[np.float64], n_states: int, *,
               turn_weight: float | None = None) -> EdgeCosts:
    """The move cost components of ``weights`` on a grid with ``step``; exact integers when possible.

    ``turn_weight`` overrides k2 (the length-only baselines pass 0).
    """
    fuel = np.full(3, weights.k1) if weights.fuel_nodes else weights.k1 * np.asarray(step, float)
    threat_end = 0.5 * weights.k_threat * np.asarray(step, float)
    turn = weights.k2 if turn_weight is None else float(turn_weight)
    values = np.concatenate([fuel, threat_end, [turn]])
    if np.any(values < 0) or not np.all(np.isfinite(values)):
        raise PlanningError(f"cost weights must be finite and non-negative (got {weights})")
    unit = _common_unit(values, n_states)
    if unit is None:
        return EdgeCosts(fuel.astype(np.float64), threat_end.astype(np.float64), float(turn), 1.0)
    ints = np.rint(values / unit).astype(np.int64)
    return EdgeCosts(ints[0:3].copy(), ints[3:6].copy(), int(ints[6]), unit)


@njit(cache=True)
def turn_search(blocked, shape, fuel, threat_end, threat, turn_p, turn_s, h_fuel, h_turn_p, h_turn_s,
                start, goal):
    """Best-first search over (cell, axis) states with lexicographic cost (primary, secondary).

    A move along axis b costs (fuel[b] + threat_end[b] * ends-in-threat + turn_p * [axis change],
    turn_s * [axis change]). The heuristic per state is (sum_a |goal_a - c_a| * h_fuel[a] + h_turn_p * T,
    h_turn_s * T), T = |axes still to fly with the current axis| - 1; zeros give plain Dijkstra.
    ``blocked``/``threat`` are flat C-order masks. Returns (path of flat cells, primary cost, secondary
    cost, states settled); the path is empty when the goal is unreachable.
    """
    nx, ny, nz = shape[0], shape[1], shape[2]
    stride = np.array([ny * nz, nz, 1], np.int64)
    n_states = 3 * nx * ny * nz
    gx, gy, gz = goal // (ny * nz), (goal // nz) % ny, goal % nz
    if start == goal:
        return np.array([start], np.int64), fuel[0] * 0, 0, 0

    g_p = np.empty(n_states, fuel.dtype)
    g_s = np.empty(n_states, np.int64)
    pred = np.empty(n_states, np.int64)
    kp = np.empty(n_states, fuel.dtype)
    ks = np.empty(n_states, np.int64)
    item = np.empty(n_states, np.int64)
    pos = np.full(n_states, -1, np.int64)
    size = 0
    settled = 0

    s = -1  # the state being expanded; -1 is the start, "no move yet"
    cell = start
    axis = -1
    base_p = fuel[0] * 0
    base_s = 0
    while True:
        cx, cy, cz = cell // (ny * nz), (cell // nz) % ny, cell % nz
        here_threat = 1 if threat[cell] else 0
        for b in range(3):
            c_b = cx if b == 0 else (cy if b == 1 else cz)
            n_b = nx if b == 0 else (ny if b == 1 else nz)
            turned = axis >= 0 and b != axis
            for sign in (1, -1):
                nc_b = c_b + sign
                if nc_b < 0 or nc_b >= n_b:
                    continue
                nb = cell + sign * stride[b]
                if blocked[nb]:
                    continue
                t = nb * 3 + b
                if pos[t] == CLOSED:
                    continue
                ends = here_threat + (1 if threat[nb] else 0)
                cost_p = base_p + fuel[b] + threat_end[b] * ends
                cost_s = base_s
                if turned:
                    cost_p += turn_p
                    cost_s += turn_s
                if pos[t] >= 0 and (cost_p > g_p[t] or (cost_p == g_p[t] and cost_s >= g_s[t])):
                    continue
                g_p[t] = cost_p
                g_s[t] = cost_s
                pred[t] = s
                # heuristic of t = (nb, b)
                dx = abs(gx - (cx + (sign if b == 0 else 0)))
                dy = abs(gy - (cy + (sign if b == 1 else 0)))
                dz = abs(gz - (cz + (sign if b == 2 else 0)))
                need = (1 if dx > 0 else 0) + (1 if dy > 0 else 0) + (1 if dz > 0 else 0)
                d_b = dx if b == 0 else (dy if b == 1 else dz)
                turns_left = need - (1 if d_b > 0 else 0)  # |needed axes with b| - 1
                h_p = dx * h_fuel[0] + dy * h_fuel[1] + dz * h_fuel[2] + h_turn_p * turns_left
                size = heap_set(kp, ks, item, pos, size, t, cost_p + h_p, cost_s + h_turn_s * turns_left)
        if size == 0:
            return np.empty(0, np.int64), base_p, base_s, settled
        s, size = heap_pop(kp, ks, item, pos, size)
        settled += 1
        cell = s // 3
        axis = s % 3
        base_p = g_p[s]
        base_s = g_s[s]
        if cell == goal:
            break

    n = 1
    t = s
    while t >= 0:
        n += 1
        t = pred[t]
    path = np.empty(n, np.int64)
    path[0] = start
    t = s
    k = n - 1
    while t >= 0:
        path[k] = t // 3
        k -= 1
        t = pred[t]
    return path, base_p, base_s, settled


@dataclass(frozen=True)
class ExactSolution:
    """An optimal path (flat cells), its cost as the search computed it, and the states settled."""

    path_flat: NDArray[np.int64]
    cost: float
    settled: int


def solve_exact(problem: PlanningProblem, *, astar: bool = True) -> ExactSolution:
    """Minimise k1*C_fuel + k2*C_turns + k_threat*C_threat from start to goal (A*, or Dijkstra if not astar)."""
    g = problem.grid
    n_states = 3 * g.n_points
    c = edge_costs(problem.weights, g.step, n_states)
    h_fuel = c.fuel if astar else np.zeros_like(c.fuel)
    h_turn = c.turn if astar else c.turn * 0
    path, cost_p, _, settled = turn_search(
        g.blocked.ravel(), np.array(g.shape, np.int64), c.fuel, c.threat_end, g.threat.ravel(), c.turn, 0,
        h_fuel, h_turn, 0, problem.start_flat, problem.goal_flat)
    if path.size == 0:
        raise PlanningError(f"{problem.name}: the goal is unreachable from the start")
    return ExactSolution(path, float(cost_p) * c.unit, int(settled))


class OptimalPlanner:
    """The exact optimum of the shared cost (no parameters); see the module docstring."""

    name = "optimal"
    variant = "exact"
    specs = PlannerSpecs(stochastic=False, iterative=False, bytes_per_point=BYTES_PER_POINT)

    def working_set_bytes(self, problem: PlanningProblem) -> float:
        return 0.0  # all per grid point (specs.bytes_per_point)

    def solve(self, problem: PlanningProblem, rng: np.random.Generator | None = None,
              until: Termination | None = None) -> PlanResult:
        started = time.perf_counter()
        refuse_if_cancelled(self, until)
        sol = solve_exact(problem)
        res = make_result(self, problem, sol.path_flat, seed=None, evaluations=sol.settled,
                          history=[], started=started, params={})
        return dataclasses.replace(res, history=(res.cost.total,))
