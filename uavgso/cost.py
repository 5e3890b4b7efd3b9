"""The path cost of the paper (eqs. 2-4) with its breakdown, for grid paths given as flat cell indices.

C = k1*C_fuel + k2*C_turns + k3*C_end (+ k_threat*C_threat)
- C_fuel: path length in metres (``fuel: length``) or the number of path nodes, start included (``fuel:
  nodes``, the authors' code; a straight line of n moves costs n + 1). This counting reproduces the optimum
  values of docs/algorithm.md ("Reference optima") on the paper profile (271 / 241 / 277).
- C_turns: interior points where consecutive moves are not parallel (non-zero cross product).
- C_end: Euclidean distance in metres from the path's last point to the goal (0 when it arrives).
- C_threat: metres flown inside soft threat areas (a move counts half for each end inside one).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import NDArray

from .spec import CostSpec


@dataclass(frozen=True)
class CostWeights:
    k1: float = 1.0
    k2: float = 1.0
    k3: float = 80.0
    k_threat: float = 10.0
    fuel_nodes: bool = False

    @classmethod
    def from_spec(cls, c: CostSpec) -> "CostWeights":
        return cls(c.k1, c.k2, c.k3, c.k_threat, c.fuel == "nodes")

    def as_array(self) -> NDArray[np.float64]:
        """(k1, k2, k3, k_threat, fuel_nodes) for the compiled kernels."""
        return np.array([self.k1, self.k2, self.k3, self.k_threat, float(self.fuel_nodes)])


@dataclass(frozen=True)
class CostBreakdown:
    total: float
    fuel: float
    turns: int
    end: float
    threat: float
    length_m: float

    def as_dict(self) -> dict[str, float]:
        return {"total": self.total, "fuel": self.fuel, "turns": self.turns, "end": self.end,
                "threat": self.threat, "length_m": self.length_m}


@njit(cache=True, inline="always")
def move_axis(d, shape):
    """The axis of a 6-connected move given as a flat-index difference (single-layer grids included)."""
    if (d == 1 or d == -1) and shape[2] > 1:
        return 2
    if (d == shape[2] or d == -shape[2]) and shape[1] > 1:
        return 1
    return 0


@njit(cache=True)
def move_terms(cells, m, prev_axis, shape, step, threat):
    """(length_m, turns, threat_m) of the moves of cells[:m], a turn counted at cells[0] when the first move
    leaves ``prev_axis`` (-1: no move before)."""
    length = 0.0
    threat_m = 0.0
    turns = 0
    pa = prev_axis
    for k in range(1, m):
        axis = move_axis(cells[k] - cells[k - 1], shape)
        length += step[axis]
        if threat[cells[k]]:
            threat_m += 0.5 * step[axis]
        if threat[cells[k - 1]]:
            threat_m += 0.5 * step[axis]
        if pa >= 0 and axis != pa:
            turns += 1
        pa = axis
    return length, turns, threat_m


@njit(cache=True)
def cost_terms(path, shape, step, goal, weights, threat):
    """(total, fuel, turns, end, threat_m, length_m) of a flat-index path; ``threat`` is the flat mask."""
    ny, nz = shape[1], shape[2]
    n = path.shape[0]
    length, turns, threat_m = move_terms(path, n, -1, shape, step, threat)
    last = path[n - 1]
    lx = last // (ny * nz)
    ly = (last // nz) % ny
    lz = last % nz
    ex = (lx - goal[0]) * step[0]
    ey = (ly - goal[1]) * step[1]
    ez = (lz - goal[2]) * step[2]
    end = np.sqrt(ex * ex + ey * ey + ez * ez)
    fuel = float(n) if weights[4] > 0.5 else length
    total = weights[0] * fuel + weights[1] * turns + weights[2] * end + weights[3] * threat_m
    return total, fuel, turns, end, threat_m, length


def path_cost(path_flat: NDArray[np.int64], shape: tuple[int, int, int], step: NDArray[np.float64],
              goal_idx: NDArray[np.int64], weights: CostWeights, threat_flat: NDArray[np.bool_]) -> CostBreakdown:
    """The cost breakdown of a 6-connected grid path (flat indices)."""
    t = cost_terms(np.ascontiguousarray(path_flat, np.int64), np.array(shape, np.int64), step,
                   np.asarray(goal_idx, np.int64), weights.as_array(), threat_flat)
    return CostBreakdown(float(t[0]), float(t[1]), int(t[2]), float(t[3]), float(t[4]), float(t[5]))
