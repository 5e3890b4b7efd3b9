"""Any-angle search over a site at kilometre scale: Lazy Theta* on a block-sparse grid, coarse to fine.

A dense voxel grid of a 2 km x 2 km x 120 m site at 1 m has 480 M points, and a search needs some 40 bytes
per point: it does not fit. So the search runs twice, on grids stored as 8 x 8 x 8 blocks of which only some
exist (``BlockGrid``):

1. **coarse**: every block of a grid k times coarser than ``grid.step`` (the smallest k with at most
   ``COARSE_POINTS`` points), over the whole map; where it finds no way (a passage narrower than its step),
   again at half the step, while that fits the memory;
2. **fine**: at ``grid.step``, only the blocks within ``tube_m`` of the coarse route (its polyline,
   shortened in the continuous map first), so that the route can still shift to a passage or a roof the
   coarse grid could not resolve.

A point is blocked when it is out of bounds or inside an obstacle (the compiled exact point test of
``uavgso.collide``, grown by its tolerance); a point outside the blocks is no point. Lazy Theta* (as in
``uavgso.anyangle``: a point's parent may be any point it sees, tested lazily when the point is expanded)
tests every move and every line of sight with the compiled exact segment test, so the route's legs are free
of the obstacles themselves, whatever the grid's step. The mission's start and goal join the grid at the
nearest free point each sees. Where the start sees the goal, the route is that one straight leg.
Deterministic.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import NDArray

from ..collide import BOX, CYLINDER, PAD_M, Obstacles, footprint_distance, in_bounds, near_box, segment_free
from ..geometry import EPS
from ..errors import MissionFileError, PlanningError
from ..grid import axis_counts
from ..planners._heap import CLOSED, heap_pop, heap_set, pred_path
from ..shorten import shorten

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

BLOCK = 8  # points per block edge
_SHIFT = 3
_CELLS = BLOCK**3
COARSE_POINTS = 2_000_000  # the coarse grid's size at most (whole map)
#: bytes per grid point of a search: blocked (1), g and the heap's two keys (8 each), parent, heap slot and
#: heap item (4 each)
BYTES_PER_POINT = 37
#: the searches' heuristic weights (weighted A*): routes at most about 1 % (3 %) longer than the grid's
#: shortest, for a fraction of the expansions (a plain heuristic floods every point nearly as good); the fine
#: search only refines the coarse one's way, which its shortening straightens anyway
COARSE_WEIGHT = 1.01
FINE_WEIGHT = 1.03
_END_RADIUS = 3  # the start and the goal join a free point at most this many steps away per axis


@dataclass(frozen=True)
class BlockGrid:
    """Grid points ``origin + i * step`` (``dims`` per axis), stored as the blocks listed in ``slots``.

    ``table`` maps a block's (bx, by, bz) to its slot (-1: absent), flattened over ``table_shape``; a point's
    address is ``slot * 512 + local index`` (x, y, z within the block, z fastest)."""

    origin: FloatArray
    step: FloatArray
    dims: IntArray
    table: IntArray
    table_shape: IntArray
    slots: IntArray  # (n_slots, 3) block coordinates

    @classmethod
    def build(cls, origin: FloatArray, step: FloatArray, dims: IntArray, blocks: NDArray[np.bool_]) -> "BlockGrid":
        """The grid of the blocks ``blocks[bx, by, bz]`` marks."""
        slots = np.argwhere(blocks).astype(np.int64)
        table = np.full(blocks.size, -1, np.int64)
        table[np.ravel_multi_index(tuple(slots.T), blocks.shape)] = np.arange(len(slots))
        return cls(np.asarray(origin, float), np.asarray(step, float), np.asarray(dims, np.int64), table,
                   np.array(blocks.shape, np.int64), slots)

    @property
    def n_points(self) -> int:
        return len(self.slots) * _CELLS

    def address(self, idx: IntArray) -> int:
        return int(_address(int(idx[0]), int(idx[1]), int(idx[2]), self.dims, self.table, self.table_shape))

    def index(self, addresses: IntArray) -> IntArray:
        """Grid indices (n, 3) of addresses."""
        a = np.asarray(addresses, np.int64)
        loc = a & (_CELLS - 1)
        return self.slots[a >> (3 * _SHIFT)] * BLOCK + np.column_stack([loc >> 6, (loc >> 3) & 7, loc & 7])


def block_shape(dims: IntArray) -> tuple[int, int, int]:
    return tuple(int(v) for v in (np.asarray(dims) + BLOCK - 1) // BLOCK)  # type: ignore[return-value]


@njit(cache=True, inline="always")
def _address(x, y, z, dims, table, tshape):
    if x < 0 or y < 0 or z < 0 or x >= dims[0] or y >= dims[1] or z >= dims[2]:
        return -1
    slot = table[((x >> _SHIFT) * tshape[1] + (y >> _SHIFT)) * tshape[2] + (z >> _SHIFT)]
    if slot < 0:
        return -1
    return (slot << (3 * _SHIFT)) | ((x & 7) << 6) | ((y & 7) << 3) | (z & 7)


@njit(cache=True, inline="always")
def _xyz(a, slots):
    slot = a >> (3 * _SHIFT)
    loc = a & (_CELLS - 1)
    return slots[slot, 0] * BLOCK + (loc >> 6), slots[slot, 1] * BLOCK + ((loc >> 3) & 7), \
        slots[slot, 2] * BLOCK + (loc & 7)


@njit(cache=True, inline="always")
def _pt(a, slots, origin, step):
    x, y, z = _xyz(a, slots)
    return origin[0] + x * step[0], origin[1] + y * step[1], origin[2] + z * step[2]


@njit(cache=True)
def _sees(a, b, slots, origin, step, geo):
    ax, ay, az = _pt(a, slots, origin, step)
    bx, by, bz = _pt(b, slots, origin, step)
    return segment_free(ax, ay, az, bx, by, bz, geo)


@njit(cache=True)
def _dist(a, b, slots, origin, step):
    ax, ay, az = _pt(a, slots, origin, step)
    bx, by, bz = _pt(b, slots, origin, step)
    return math.sqrt((ax - bx) ** 2 + (ay - by) ** 2 + (az - bz) ** 2)


@njit(cache=True)
def _z_cells(z0, z1, oz, sz, bz):
    """The range [k0, k1) of a block's z layers (block row bz) whose height lies within [z0, z1]."""
    k0 = max(int(math.ceil((z0 - oz) / sz)) - bz * BLOCK, 0)
    k1 = min(int(math.floor((z1 - oz) / sz)) - bz * BLOCK + 1, BLOCK)
    return k0, k1


@njit(cache=True)
def mark_blocked(slots, dims, origin, step, geo):
    """blocked[address]: points outside the grid, out of bounds or inside an obstacle (grown by the kernels'
    tolerance). Per block, the obstacles near it (``near_box``) are tested column by column: the 2-D test
    once per column, then the column's points within the obstacle's height range."""
    kind, shape, aabb, bounds, edges, edge_start = geo[0], geo[1], geo[2], geo[3], geo[10], geo[11]
    tol = EPS + PAD_M
    blocked = np.zeros(len(slots) * _CELLS, np.bool_)
    near = np.empty(len(kind), np.int64)
    lo = np.empty(3)
    hi = np.empty(3)
    for slot in range(len(slots)):
        base = slot * _CELLS
        for loc in range(_CELLS):
            x, y, z = _xyz(base + loc, slots)
            if x >= dims[0] or y >= dims[1] or z >= dims[2] or not in_bounds(
                    origin[0] + x * step[0], origin[1] + y * step[1], origin[2] + z * step[2], bounds):
                blocked[base + loc] = True
        for ax in range(3):
            lo[ax] = origin[ax] + slots[slot, ax] * BLOCK * step[ax]
            hi[ax] = lo[ax] + (BLOCK - 1) * step[ax]
        for j in range(near_box(lo, hi, geo, near)):
            k = near[j]
            box, s = aabb[k], shape[k]
            if kind[k] == BOX:
                k0, k1 = _z_cells(s[2] - tol, s[5] + tol, origin[2], step[2], slots[slot, 2])
            elif kind[k] == CYLINDER:
                k0, k1 = _z_cells(s[3] - tol, s[4] + tol, origin[2], step[2], slots[slot, 2])
            else:
                k0, k1 = _z_cells(s[0] - tol, s[1] + tol, origin[2], step[2], slots[slot, 2])
            if k0 >= k1:
                continue
            for lx in range(BLOCK):
                x = lo[0] + lx * step[0]
                if x < box[0] or x > box[3]:
                    continue
                for ly in range(BLOCK):
                    y = lo[1] + ly * step[1]
                    if y < box[1] or y > box[4]:
                        continue
                    if kind[k] == BOX:
                        inside = s[0] - tol <= x <= s[3] + tol and s[1] - tol <= y <= s[4] + tol
                    elif kind[k] == CYLINDER:
                        inside = math.hypot(x - s[0], y - s[1]) <= s[2] + tol
                    else:
                        inside = footprint_distance(x, y, edges, edge_start[k], edge_start[k + 1]) <= tol
                    if inside:
                        row = base + (lx << 6) + (ly << 3)
                        for lz in range(k0, k1):
                            blocked[row + lz] = True
    return blocked


@njit(cache=True)
def lazy_theta(blocked, slots, dims, table, tshape, origin, step, start, goal, geo, weight):
    """Lazy Theta* from address ``start`` to ``goal``; returns (addresses of the path, expanded count)."""
    n = len(blocked)
    g = np.full(n, np.inf)
    parent = np.full(n, -1, np.int32)
    kp = np.empty(n)
    ks = np.empty(n)
    item = np.empty(n, np.int32)
    pos = np.full(n, -1, np.int32)
    gx, gy, gz = _pt(goal, slots, origin, step)
    g[start] = 0.0
    parent[start] = start
    size = heap_set(kp, ks, item, pos, 0, start, 0.0, 0.0)
    expanded = 0
    reached = False
    cand_val = np.empty(26)
    cand = np.empty(26, np.int64)
    while size > 0:
        s, size = heap_pop(kp, ks, item, pos, size)
        expanded += 1
        sx, sy, sz = _xyz(s, slots)
        p = parent[s]
        if p != s and not _sees(p, s, slots, origin, step, geo):
            count = 0  # the best expanded neighbour that sees s
            for dx in range(-1, 2):
                for dy in range(-1, 2):
                    for dz in range(-1, 2):
                        m = _address(sx + dx, sy + dy, sz + dz, dims, table, tshape)
                        if m >= 0 and m != s and pos[m] == CLOSED and parent[m] >= 0:
                            cand_val[count] = g[m] + _dist(m, s, slots, origin, step)
                            cand[count] = m
                            count += 1
            arg = -1
            for k in np.argsort(cand_val[:count]):
                if _sees(cand[k], s, slots, origin, step, geo):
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
                    m = _address(sx + dx, sy + dy, sz + dz, dims, table, tshape)
                    if m < 0 or m == s or blocked[m] or pos[m] == CLOSED:
                        continue
                    val = g[p] + _dist(p, m, slots, origin, step)
                    if val < g[m]:
                        g[m] = val
                        parent[m] = p
                        mx, my, mz = _pt(m, slots, origin, step)
                        h = math.sqrt((mx - gx) ** 2 + (my - gy) ** 2 + (mz - gz) ** 2)
                        size = heap_set(kp, ks, item, pos, size, m, val + weight * h, -val)
    if not reached:
        return np.empty(0, np.int64), expanded
    return pred_path(parent, start, goal), expanded


def _end_address(grid: BlockGrid, blocked: NDArray[np.bool_], p: FloatArray, obs: Obstacles) -> int:
    """The address of the free grid point nearest to ``p`` (at most _END_RADIUS steps per axis) that sees
    it, or -1."""
    r = np.arange(-_END_RADIUS, _END_RADIUS + 1)
    offsets = np.stack(np.meshgrid(r, r, r, indexing="ij"), axis=-1).reshape(-1, 3)
    idx = np.rint((p - grid.origin) / grid.step).astype(np.int64) + offsets
    addr = np.array([grid.address(i) for i in idx])
    ok = addr >= 0
    ok[ok] = ~blocked[addr[ok]]
    idx, addr = idx[ok], addr[ok]
    q = grid.origin + idx * grid.step
    order = np.argsort(np.linalg.norm(q - p, axis=1), kind="stable")
    for k in order:
        if obs.segments_free(p, q[k])[0]:
            return int(addr[k])
    return -1


@dataclass(frozen=True)
class Level:
    """One search: its grid step, how many points it had and expanded, and the route found (None: none)."""

    step_m: float
    points: int
    expanded: int
    route: FloatArray | None
    weight: float


def search_level(grid: BlockGrid, start: FloatArray, goal: FloatArray, obs: Obstacles, weight: float) -> Level:
    """Lazy Theta* on ``grid`` from the mission's start to its goal (the route framed by both), its heuristic
    weighted by ``weight``."""
    blocked = mark_blocked(grid.slots, grid.dims, grid.origin, grid.step, obs.kernel)
    a, b = _end_address(grid, blocked, start, obs), _end_address(grid, blocked, goal, obs)
    if a < 0 or b < 0:
        return Level(float(grid.step[0]), grid.n_points, 0, None, weight)
    cells, expanded = lazy_theta(blocked, grid.slots, grid.dims, grid.table, grid.table_shape, grid.origin,
                                 grid.step, a, b, obs.kernel, weight)
    if cells.size == 0:
        return Level(float(grid.step[0]), grid.n_points, int(expanded), None, weight)
    pts = np.vstack([start, grid.origin + grid.index(cells) * grid.step, goal])
    keep = np.ones(len(pts), dtype=bool)
    keep[1:] = np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-9
    return Level(float(grid.step[0]), grid.n_points, int(expanded), pts[keep], weight)


def coarse_factor(dims: IntArray, limit: int = COARSE_POINTS) -> int:
    """The smallest k whose every-k-th-point grid has at most ``limit`` points."""
    return max(1, int(math.ceil((float(np.prod(dims)) / limit) ** (1.0 / 3.0) - 1e-9)))


def coarse_grid(lo: FloatArray, hi: FloatArray, step: FloatArray, k: int) -> BlockGrid:
    dims = np.array(axis_counts(lo, hi, step * k), np.int64)
    return BlockGrid.build(lo, step * k, dims, np.ones(block_shape(dims), bool))


def tube_blocks(dims: IntArray, origin: FloatArray, step: FloatArray, route: FloatArray,
                radius_m: float) -> NDArray[np.bool_]:
    """The blocks of the grid whose points may lie within ``radius_m`` of the polyline ``route``."""
    shape = block_shape(dims)
    blocks = np.zeros(shape, bool)
    size = BLOCK * step
    reach = radius_m + 0.5 * float(np.linalg.norm(size))
    centre0 = origin + 0.5 * (size - step)
    for a, b in zip(route[:-1], route[1:]):
        lo = np.clip(np.floor((np.minimum(a, b) - reach - origin) / size).astype(int), 0, np.array(shape) - 1)
        hi = np.clip(np.floor((np.maximum(a, b) + reach - origin) / size).astype(int), 0, np.array(shape) - 1)
        ii = np.stack(np.meshgrid(*(np.arange(lo[k], hi[k] + 1) for k in range(3)), indexing="ij"), -1).reshape(-1, 3)
        c = centre0 + ii * size
        d = b - a
        t = np.clip(((c - a) @ d) / max(float(d @ d), 1e-300), 0.0, 1.0)
        near = np.linalg.norm(c - (a + t[:, None] * d), axis=1) <= reach
        blocks[tuple(ii[near].T)] = True
    return blocks


@dataclass(frozen=True)
class SiteRoute:
    """The route found, and the searches that found it."""

    points: FloatArray  # (K, 3): start, grid points, goal
    levels: tuple[Level, ...]

    @property
    def expanded(self) -> int:
        return sum(level.expanded for level in self.levels)


TUBE_STEPS = 2.5  # the fine search's tube reaches this many coarse steps from the coarse route


def site_route(start: FloatArray, goal: FloatArray, lo: FloatArray, hi: FloatArray, step: FloatArray,
               world, max_points: int | None = None) -> SiteRoute:
    """The any-angle route over the site (module docstring); PlanningError when none is found, and
    MissionFileError when the fine search would need more than ``max_points`` grid points."""
    obs = Obstacles.from_world(world)
    if obs.segments_free(start, goal)[0]:
        return SiteRoute(np.vstack([start, goal]), ())
    dims = np.array(axis_counts(lo, hi, step), np.int64)
    k = coarse_factor(dims)
    tried = []
    while True:  # a passage narrower than the coarse step: the coarse search again at half the step
        grid = coarse_grid(lo, hi, step, k)
        if tried and max_points is not None and grid.n_points > max_points:
            break
        coarse = search_level(grid, start, goal, obs, COARSE_WEIGHT)
        tried.append(coarse)
        if coarse.route is not None or k == 1:
            break
        k = max(1, k // 2)
    if coarse.route is None:
        steps = ", ".join(f"{lv.step_m:g}" for lv in tried)
        raise PlanningError(f"no route from the start to the goal on the {steps} m search grids (obstacles, the "
                            "bounds or the altitude band separate them)")
    if k == 1:
        return SiteRoute(coarse.route, tuple(tried))
    axis = shorten(coarse.route, world)
    blocks = tube_blocks(dims, lo, step, axis, TUBE_STEPS * k * float(np.max(step)))
    points = int(blocks.sum()) * _CELLS
    if max_points is not None and points > max_points:
        raise MissionFileError(f"grid: the fine search along the route would take {points:,} grid points at step "
                               f"{step.tolist()}, more than grid.max_memory_mb allows ({max_points:,}); use a "
                               "coarser step or raise the limit")
    fine = search_level(BlockGrid.build(lo, step, dims, blocks), start, goal, obs, FINE_WEIGHT)
    route = fine.route if fine.route is not None else coarse.route  # (never seen) the coarse route is free
    return SiteRoute(route, (*tried, fine))
