"""Any-angle search: Lazy Theta* on the 26-connected voxel grid, with exact line of sight.

Source: Nash, Koenig and Tovey, "Lazy Theta*: Any-Angle Path Planning and Path Length Analysis in 3D"
(AAAI 2010). A* over the free grid points, where a point's parent may be any earlier point it sees, not
just a neighbour: a neighbour n of the expanded point s is first given s's parent p (cost g(p) + |p - n|)
without a test; when n is expanded, the segment p-n is tested, and if it is blocked n takes the best
neighbour it has among the expanded points instead (whose move to n is tested too; the grid guarantees only
the 6 axis moves). Line of sight is the exact segment test of the continuous map (``uavgso.collide``), not a
voxel walk, so the path's legs are free of the inflated obstacles themselves, and its corners may sit at
any grid point, not only where a 6-connected staircase turns.

The heuristic is the Euclidean distance to the goal (consistent); ties prefer the larger g. The result is
the chain of grid points from the start's to the goal's, framed by the mission's exact start and goal.
Deterministic.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import NDArray

from .collide import Obstacles, segment_free
from .errors import PlanningError
from .planners._heap import CLOSED, heap_pop, heap_set, pred_path
from .geometry import World
from .problem import PlanningProblem

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class AnyAnglePath:
    """The polyline (start, grid points..., goal) and the number of expanded grid points."""

    points: FloatArray
    expanded: int


@njit(cache=True, inline="always")
def _xyz(c, ny, nz):
    return c // (ny * nz), (c // nz) % ny, c % nz


@njit(cache=True, inline="always")
def _pt(c, ny, nz, origin, step):
    x, y, z = _xyz(c, ny, nz)
    return origin[0] + x * step[0], origin[1] + y * step[1], origin[2] + z * step[2]


@njit(cache=True)
def _sees(c, d, ny, nz, origin, step, geo):
    ax, ay, az = _pt(c, ny, nz, origin, step)
    bx, by, bz = _pt(d, ny, nz, origin, step)
    return segment_free(ax, ay, az, bx, by, bz, geo)


@njit(cache=True)
def _dist(c, d, ny, nz, origin, step):
    ax, ay, az = _pt(c, ny, nz, origin, step)
    bx, by, bz = _pt(d, ny, nz, origin, step)
    return math.sqrt((ax - bx) ** 2 + (ay - by) ** 2 + (az - bz) ** 2)


@njit(cache=True)
def lazy_theta(blocked, shape, origin, step, start, goal, geo, axis_free):
    """Lazy Theta* from flat cell ``start`` to ``goal``; returns (cells of the path, expanded count)."""
    nx, ny, nz = shape[0], shape[1], shape[2]
    n = nx * ny * nz
    g = np.full(n, np.inf)
    parent = np.full(n, -1, np.int64)
    kp = np.empty(n)
    ks = np.empty(n)
    item = np.empty(n, np.int64)
    pos = np.full(n, -1, np.int64)
    gx, gy, gz = _pt(goal, ny, nz, origin, step)
    g[start] = 0.0
    parent[start] = start
    size = heap_set(kp, ks, item, pos, 0, start, 0.0, 0.0)
    expanded = 0
    reached = False
    cand_val = np.empty(26)
    cand = np.empty(26, np.int64)
    cand_axis = np.empty(26, np.bool_)
    while size > 0:
        s, size = heap_pop(kp, ks, item, pos, size)
        expanded += 1
        sx, sy, sz = _xyz(s, ny, nz)
        p = parent[s]
        if p != s and not _sees(p, s, ny, nz, origin, step, geo):
            # the best expanded neighbour whose move to s is free (axis moves are, by the grid)
            count = 0
            for dx in range(-1, 2):
                for dy in range(-1, 2):
                    for dz in range(-1, 2):
                        x, y, z = sx + dx, sy + dy, sz + dz
                        if (dx == 0 and dy == 0 and dz == 0) or x < 0 or y < 0 or z < 0 or x >= nx \
                                or y >= ny or z >= nz:
                            continue
                        m = (x * ny + y) * nz + z
                        if pos[m] == CLOSED and parent[m] >= 0:
                            cand_val[count] = g[m] + _dist(m, s, ny, nz, origin, step)
                            cand[count] = m
                            cand_axis[count] = axis_free and abs(dx) + abs(dy) + abs(dz) == 1
                            count += 1
            arg = -1
            for k in np.argsort(cand_val[:count]):
                if cand_axis[k] or _sees(cand[k], s, ny, nz, origin, step, geo):
                    arg = cand[k]
                    g[s] = cand_val[k]
                    break
            if arg < 0:
                parent[s] = -1  # no tested way in: a dead end
                continue
            parent[s] = arg
        if s == goal:
            reached = True
            break
        p = parent[s]
        for dx in range(-1, 2):
            for dy in range(-1, 2):
                for dz in range(-1, 2):
                    x, y, z = sx + dx, sy + dy, sz + dz
                    if (dx == 0 and dy == 0 and dz == 0) or x < 0 or y < 0 or z < 0 or x >= nx or y >= ny \
                            or z >= nz:
                        continue
                    m = (x * ny + y) * nz + z
                    if blocked[m] or pos[m] == CLOSED:
                        continue
                    val = g[p] + _dist(p, m, ny, nz, origin, step)
                    if val < g[m]:
                        g[m] = val
                        parent[m] = p
                        mx, my, mz = _pt(m, ny, nz, origin, step)
                        h = math.sqrt((mx - gx) ** 2 + (my - gy) ** 2 + (mz - gz) ** 2)
                        size = heap_set(kp, ks, item, pos, size, m, val + h, -val)
    if not reached:
        return np.empty(0, np.int64), expanded
    return pred_path(parent, start, goal), expanded


def _end_cell(blocked: NDArray[np.bool_], origin: FloatArray, step: FloatArray, p: FloatArray,
              obs: Obstacles) -> int:
    """The free search grid point nearest to ``p`` among the 27 around it that sees it (flat index), or -1."""
    shape = np.array(blocked.shape)
    base = np.rint((p - origin) / step).astype(np.int64)
    best, arg = np.inf, -1
    for off in np.ndindex(3, 3, 3):
        idx = base + np.array(off) - 1
        if np.any(idx < 0) or np.any(idx >= shape) or blocked[tuple(idx)]:
            continue
        q = origin + idx * step
        d = float(np.linalg.norm(q - p))
        if d < best and obs.segments_free(p, q)[0]:
            best, arg = d, int(np.ravel_multi_index(tuple(idx), blocked.shape))
    return arg


def any_angle_path(problem: PlanningProblem, *, world: World | None = None,
                   blocked: NDArray[np.bool_] | None = None,
                   max_points: int = 300_000) -> AnyAnglePath:
    """The Lazy Theta* polyline from the mission's start to its goal; PlanningError when none is found.

    ``world`` (default: the problem's) gives the obstacles of the line-of-sight test, and ``blocked`` (default:
    the problem's grid) the grid points the search may not use: the rasterisation of ``world`` by
    ``uavgso.grid``, or more (then the grid still guarantees that axis moves between free points are free).
    A grid of more than ``max_points`` points is searched on every k-th point per axis (the smallest k that
    fits), with every move tested: the route is refined by shortening afterwards, and a passage narrower
    than the coarse step is missed.
    """
    grid = problem.grid
    world = world or problem.world
    blocked = grid.blocked if blocked is None else blocked
    obs = Obstacles.from_world(world)
    k = max(1, int(math.ceil((grid.n_points / max_points) ** (1.0 / 3.0) - 1e-9)))
    coarse = np.ascontiguousarray(blocked[::k, ::k, ::k])
    step = grid.step * k
    start = _end_cell(coarse, grid.origin, step, problem.start, obs)
    goal = _end_cell(coarse, grid.origin, step, problem.goal, obs)
    if start < 0 or goal < 0:
        raise PlanningError(f"{problem.name}: the start or the goal sees no free point of the search grid")
    cells, expanded = lazy_theta(coarse.ravel(), np.array(coarse.shape, np.int64), grid.origin, step, start, goal,
                                 obs.kernel, k == 1)
    if cells.size == 0:
        raise PlanningError(f"{problem.name}: the any-angle search found no path from start to goal")
    idx = np.column_stack(np.unravel_index(cells, coarse.shape))
    pts = np.vstack([problem.start, grid.origin + idx * step, problem.goal])
    keep = np.ones(len(pts), dtype=bool)
    keep[1:] = np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-9
    return AnyAnglePath(pts[keep], int(expanded))
