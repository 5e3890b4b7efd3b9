"""Honest ends: a grid path framed by the mission's own start and goal where those lie off the grid.

The planners search between the grid points nearest to the start and the goal (``start_idx``, ``goal_idx``),
which lie up to half a step from them (the large scenario's goal is at z 14.55 on a 1 m grid: its path ended
0.45 m short, with ``cost.end`` 0 and ``reached`` true). ``build_problem`` has already checked the straight leg
from each end to its grid point (``World.segments_free``), so:

- a path that starts at the start's grid point is preceded by the start, and one that arrives at the goal's
  grid point is followed by the goal: ``path`` runs from the start to the goal themselves, and the cost
  counts the legs as the grid's moves are counted (fuel their metres, or a node each with ``fuel: nodes``;
  a turn where a leg bends from the path's move; the metres they fly inside threat areas);
- a path that stops short stays incomplete, and ``cost.end`` is the distance from its end to the goal itself.

``path_idx`` keeps the grid points only. Paths whose ends are on the grid are returned as they are.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import NDArray

from .cost import CostBreakdown
from .planners.base import PlanResult
from .problem import PlanningProblem

FloatArray = NDArray[np.float64]

_ON_GRID_M = 1e-9


def _bends(leg: FloatArray, move: FloatArray) -> bool:
    """Whether a leg and the grid move it joins are not parallel (the paper's turn: a non-zero cross product)."""
    return bool(np.linalg.norm(np.cross(leg, move)) > 1e-12 * max(1.0, float(np.linalg.norm(leg) * np.linalg.norm(move))))


def with_true_ends(problem: PlanningProblem, result: PlanResult) -> PlanResult:
    """``result`` framed by the mission's start and goal (module docstring)."""
    path = result.path
    if not len(path):
        return result
    head = bool(np.linalg.norm(problem.start - path[0]) > _ON_GRID_M)
    tail = bool(result.reached and np.linalg.norm(problem.goal - path[-1]) > _ON_GRID_M)
    c, w = result.cost, problem.weights
    end = c.end if result.reached else float(np.linalg.norm(problem.goal - path[-1]))
    if not (head or tail) and end == c.end:
        return result
    legs = []
    if head:
        legs.append((path[0] - problem.start, path[1] - path[0] if len(path) > 1 else None))
    if tail:
        legs.append((problem.goal - path[-1], path[-1] - path[-2] if len(path) > 1 else None))
    if head and tail and len(path) == 1:  # both legs meet at the one grid point
        legs = [(legs[0][0], None), (legs[1][0], legs[0][0])]
    points = np.vstack([problem.start[None, :]] * head + [path] + [problem.goal[None, :]] * tail)
    extra = np.array([np.linalg.norm(leg) for leg, _ in legs])
    turns = c.turns + sum(move is not None and _bends(leg, move) for leg, move in legs)
    ends = [(0, 1)] * head + [(len(points) - 2, len(points) - 1)] * tail
    threat = c.threat + float(sum(problem.world.threat_length(points[a], points[b])[0] for a, b in ends))
    fuel = c.fuel + (len(legs) if w.fuel_nodes else float(extra.sum()))
    cost = CostBreakdown(w.k1 * fuel + w.k2 * turns + w.k3 * end + w.k_threat * threat, fuel, turns, end, threat,
                         c.length_m + float(extra.sum()))
    return dataclasses.replace(result, path=points, cost=cost)
