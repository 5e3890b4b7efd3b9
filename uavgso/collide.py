"""Compiled exact segment tests against a World's inflated obstacles, for the searches that make many.

``World.segments_free`` is the reference (numpy, one obstacle at a time over a batch of segments); the
any-angle search and the path shortening test one segment at a time, millions of times, so they use these
numba kernels instead. They repeat the reference's arithmetic (closed sets grown by ``EPS``, the slab method
for boxes, the z-slab clip and the 2-D distance to the axis for cylinders; for prisms the z-slab clip, then
the clipped segment's start inside the footprint (even-odd rule over every ring) or within ``EPS`` of one of
its edges). Every obstacle is grown, and the
bounds' tolerance shrunk, by a further ``PAD_M`` (a nanometre), so that a segment these kernels call free is
free by the reference too, whatever the rounding of either (the searches drive vertices to within rounding
distance of a surface). Results the flight depends on are certified again with the reference.

Only obstacles near the segment are tested: the map is cut into cubic bins, each listing the obstacles whose
(padded) bounding box overlaps it, and a segment visits the bins it crosses in order (Amanatides and Woo, "A
fast voxel traversal algorithm for ray tracing", Eurographics 1987), testing each listed obstacle once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import NDArray

from .geometry import EPS, Box, Cylinder, World

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

PAD_M = 1e-9  # obstacles grow, and the bounds' tolerance shrinks, by this much beyond EPS
_TOL = EPS + PAD_M
BOX, CYLINDER, PRISM = 0, 1, 2
_BINS_PER_AXIS = 32  # along the map's longest axis
_BIN_PAD = 1e-6  # obstacles are listed in every bin within this fraction of a bin of their bounding box


@dataclass(frozen=True)
class Obstacles:
    """A World's inflated obstacles as flat arrays for the kernels; ``kernel`` is what the kernels take.

    ``kind[k]`` is BOX, CYLINDER or PRISM; ``shape[k]`` holds (lo xyz, hi xyz) for a box, (cx, cy, r, z0, z1,
    0) for a cylinder and (z0, z1, 0, 0, 0, 0) for a prism, whose ring edges (x0, y0, x1, y1) are rows
    ``edge_start[k]`` to ``edge_start[k + 1]`` of ``edges``; ``aabb[k]`` its padded bounding box; ``bounds``
    (lo xyz, hi xyz) the map's bounds; ``bin_start``/``bin_items`` list the obstacles of each bin (CSR);
    ``stamp``/``query`` are scratch that keeps a query from testing an obstacle twice.
    """

    kind: IntArray
    shape: FloatArray
    aabb: FloatArray
    bounds: FloatArray
    bin_size: float
    bin_shape: IntArray
    bin_start: IntArray
    bin_items: IntArray
    stamp: IntArray
    query: IntArray
    edges: FloatArray
    edge_start: IntArray

    @classmethod
    def from_world(cls, world: World, *, raw: bool = False) -> "Obstacles":
        """The world's inflated obstacles (``raw``: its obstacles as given, for clearances). Built once per
        world and kind, and kept with the (frozen) world: a site's thousand prisms take a while to list."""
        cache = world.__dict__.setdefault("_compiled_obstacles", {})
        if raw not in cache:
            cache[raw] = cls._build(world, raw)
        return cache[raw]

    @classmethod
    def _build(cls, world: World, raw: bool) -> "Obstacles":
        kind, shape, aabb, edges = [], [], [], []
        for s in (world.solids if raw else world.inflated):
            if isinstance(s, Box):
                kind.append(BOX)
                shape.append(np.concatenate([s.lo, s.hi]))
            elif isinstance(s, Cylinder):
                kind.append(CYLINDER)
                shape.append([s.cx, s.cy, s.r, s.z0, s.z1, 0.0])
            elif hasattr(s, "edges"):  # a uavgso.sites.prisms.Prism
                kind.append(PRISM)
                shape.append([s.z0, s.z1, 0.0, 0.0, 0.0, 0.0])
            else:  # pragma: no cover - World only holds boxes, cylinders and prisms
                raise TypeError(f"unknown solid {s!r}")
            edges.append(s.edges() if kind[-1] == PRISM else np.zeros((0, 4)))
            pad = _TOL + PAD_M
            aabb.append(np.concatenate([np.asarray(s.lo, float) - pad, np.asarray(s.hi, float) + pad]))
        box = np.array(aabb, float).reshape(-1, 6)
        lo, hi = world.bounds_lo, world.bounds_hi
        size = max(float(np.max(hi - lo)) / _BINS_PER_AXIS, 1e-6)
        bin_shape = np.maximum(np.ceil((hi - lo) / size - 1e-9).astype(np.int64), 1)
        first = np.clip(np.floor((box[:, :3] - lo) / size - _BIN_PAD).astype(np.int64), 0, bin_shape - 1)
        last = np.clip(np.floor((box[:, 3:] - lo) / size + _BIN_PAD).astype(np.int64), 0, bin_shape - 1)
        pairs = _bin_pairs(first, last, bin_shape)
        pairs = pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]
        counts = np.bincount(pairs[:, 0], minlength=int(np.prod(bin_shape)))
        start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        items = pairs[:, 1].astype(np.int64)
        edge_start = np.concatenate([[0], np.cumsum([len(e) for e in edges])]).astype(np.int64)
        return cls(np.array(kind, np.int64), np.array(shape, float).reshape(-1, 6), box,
                   np.concatenate([lo, hi]).astype(float), size, bin_shape, start, items,
                   np.zeros(len(box), np.int64), np.zeros(1, np.int64),
                   np.ascontiguousarray(np.concatenate(edges or [np.zeros((0, 4))]), float), edge_start)

    @property
    def kernel(self) -> tuple:
        """The argument every kernel takes (a tuple numba passes as one value)."""
        return (self.kind, self.shape, self.aabb, self.bounds, self.bin_size, self.bin_shape, self.bin_start,
                self.bin_items, self.stamp, self.query, self.edges, self.edge_start)

    def segments_free(self, a: FloatArray, b: FloatArray) -> NDArray[np.bool_]:
        """The kernels' answer for a batch of segments (the same contract as ``World.segments_free``)."""
        a = np.ascontiguousarray(np.atleast_2d(a), float)
        b = np.ascontiguousarray(np.atleast_2d(b), float)
        return batch_free(a, b, self.kernel)

    def distance(self, p: FloatArray) -> FloatArray:
        """Distance from each point to the nearest obstacle (``World.clearance`` for raw obstacles)."""
        return min_distance(np.ascontiguousarray(np.atleast_2d(p), float), self.kernel)


def _bin_pairs(first: IntArray, last: IntArray, bin_shape: IntArray) -> IntArray:
    """(flat bin, obstacle) for every bin of every obstacle's range [first, last] (inclusive, per axis)."""
    span = last - first + 1
    count = np.prod(span, axis=1)
    k = np.repeat(np.arange(len(first)), count)
    local = np.arange(int(count.sum())) - np.repeat(np.cumsum(count) - count, count)
    sy, sz = span[k, 1], span[k, 2]
    cx = first[k, 0] + local // (sy * sz)
    cy = first[k, 1] + (local // sz) % sy
    cz = first[k, 2] + local % sz
    return np.column_stack([(cx * bin_shape[1] + cy) * bin_shape[2] + cz, k]).astype(np.int64)


@njit(cache=True, inline="always")
def in_bounds(x, y, z, bounds):
    tol = EPS - PAD_M
    return (bounds[0] - tol <= x <= bounds[3] + tol and bounds[1] - tol <= y <= bounds[4] + tol
            and bounds[2] - tol <= z <= bounds[5] + tol)


@njit(cache=True)
def _box_hit(a, d, s):
    t0 = 0.0
    t1 = 1.0
    for ax in range(3):
        lo = s[ax] - _TOL
        hi = s[ax + 3] + _TOL
        da, pa = d[ax], a[ax]
        if abs(da) < 1e-15:
            if pa < lo or pa > hi:
                return False
            continue
        ta = (lo - pa) / da
        tb = (hi - pa) / da
        t0 = max(t0, min(ta, tb))
        t1 = min(t1, max(ta, tb))
    return t0 <= t1


@njit(cache=True, inline="always")
def _z_clip(a, d, lo, hi):
    """The part [t0, t1] of the segment a + t d (0 <= t <= 1) with lo <= z <= hi (none when t0 > t1)."""
    dz = d[2]
    if abs(dz) < 1e-15:
        if a[2] < lo or a[2] > hi:
            return 1.0, 0.0
        return 0.0, 1.0
    ta = (lo - a[2]) / dz
    tb = (hi - a[2]) / dz
    return max(0.0, min(ta, tb)), min(1.0, max(ta, tb))


@njit(cache=True, inline="always")
def _point_segment(px, py, x0, y0, x1, y1):
    """Distance from (px, py) to the segment (x0, y0)-(x1, y1)."""
    ex, ey = x1 - x0, y1 - y0
    dd = ex * ex + ey * ey
    t = ((px - x0) * ex + (py - y0) * ey) / dd if dd > 0 else 0.0
    t = min(max(t, 0.0), 1.0)
    qx, qy = x0 + t * ex - px, y0 + t * ey - py
    return math.sqrt(qx * qx + qy * qy)


@njit(cache=True)
def _cylinder_hit(a, d, s):
    t0, t1 = _z_clip(a, d, s[3] - _TOL, s[4] + _TOL)
    if t0 > t1:
        return False
    p0x, p0y = a[0] + t0 * d[0], a[1] + t0 * d[1]
    p1x, p1y = a[0] + t1 * d[0], a[1] + t1 * d[1]
    return _point_segment(s[0], s[1], p0x, p0y, p1x, p1y) <= s[2] + _TOL


@njit(cache=True, inline="always")
def _side(ax, ay, bx, by, px, py):
    return (bx - ax) * (py - ay) - (by - ay) * (px - ax)


@njit(cache=True)
def _segments_near(ax, ay, bx, by, cx, cy, dx, dy, tol):
    """Whether the 2-D segments a-b and c-d cross or come within ``tol`` of each other."""
    s1, s2 = _side(cx, cy, dx, dy, ax, ay), _side(cx, cy, dx, dy, bx, by)
    s3, s4 = _side(ax, ay, bx, by, cx, cy), _side(ax, ay, bx, by, dx, dy)
    if ((s1 > 0 > s2) or (s1 < 0 < s2)) and ((s3 > 0 > s4) or (s3 < 0 < s4)):
        return True
    return (_point_segment(ax, ay, cx, cy, dx, dy) <= tol or _point_segment(bx, by, cx, cy, dx, dy) <= tol
            or _point_segment(cx, cy, ax, ay, bx, by) <= tol or _point_segment(dx, dy, ax, ay, bx, by) <= tol)


@njit(cache=True)
def _inside_rings(x, y, edges, e0, e1):
    """Even-odd rule over the ring edges e0..e1: whether (x, y) is inside the footprint (holes excluded)."""
    inside = False
    for i in range(e0, e1):
        x0, y0, x1, y1 = edges[i, 0], edges[i, 1], edges[i, 2], edges[i, 3]
        if (y0 > y) != (y1 > y) and x < x0 + (y - y0) * (x1 - x0) / (y1 - y0):
            inside = not inside
    return inside


@njit(cache=True)
def footprint_distance(x, y, edges, e0, e1):
    """2-D distance from (x, y) to the footprint (0 inside)."""
    if _inside_rings(x, y, edges, e0, e1):
        return 0.0
    best = np.inf
    for i in range(e0, e1):
        best = min(best, _point_segment(x, y, edges[i, 0], edges[i, 1], edges[i, 2], edges[i, 3]))
    return best


@njit(cache=True)
def _prism_hit(a, d, s, box, edges, e0, e1):
    t0, t1 = _z_clip(a, d, s[0] - _TOL, s[1] + _TOL)
    if t0 > t1:
        return False
    p0x, p0y = a[0] + t0 * d[0], a[1] + t0 * d[1]
    p1x, p1y = a[0] + t1 * d[0], a[1] + t1 * d[1]
    x0, x1 = min(p0x, p1x) - _TOL, max(p0x, p1x) + _TOL
    y0, y1 = min(p0y, p1y) - _TOL, max(p0y, p1y) + _TOL
    if x1 < box[0] or x0 > box[3] or y1 < box[1] or y0 > box[4]:
        return False  # the part within the z range passes beside the footprint's box
    if _inside_rings(p0x, p0y, edges, e0, e1):
        return True
    for i in range(e0, e1):
        ex0, ey0, ex1, ey1 = edges[i, 0], edges[i, 1], edges[i, 2], edges[i, 3]
        if max(ex0, ex1) < x0 or min(ex0, ex1) > x1 or max(ey0, ey1) < y0 or min(ey0, ey1) > y1:
            continue  # the edge's box is farther than the tolerance from the segment's
        if _segments_near(p0x, p0y, p1x, p1y, ex0, ey0, ex1, ey1, _TOL):
            return True
    return False


@njit(cache=True)
def _bin_hits(b, a, d, box_lo, box_hi, geo, qid):
    """Whether a listed obstacle of bin ``b`` not yet tested in query ``qid`` touches the segment."""
    kind, shape, aabb, stamp = geo[0], geo[1], geo[2], geo[8]
    start, items = geo[6], geo[7]
    for j in range(start[b], start[b + 1]):
        k = items[j]
        if stamp[k] == qid:
            continue
        stamp[k] = qid
        box = aabb[k]
        if (box_hi[0] < box[0] or box_lo[0] > box[3] or box_hi[1] < box[1] or box_lo[1] > box[4]
                or box_hi[2] < box[2] or box_lo[2] > box[5]):
            continue
        if kind[k] == BOX:
            if _box_hit(a, d, shape[k]):
                return True
        elif kind[k] == CYLINDER:
            if _cylinder_hit(a, d, shape[k]):
                return True
        elif _prism_hit(a, d, shape[k], box, geo[10], geo[11][k], geo[11][k + 1]):
            return True
    return False


@njit(cache=True)
def segment_free(ax, ay, az, bx, by, bz, geo):
    """Whether the closed segment a-b stays in the bounds and touches no inflated obstacle."""
    bounds, size, nb = geo[3], geo[4], geo[5]
    if not (in_bounds(ax, ay, az, bounds) and in_bounds(bx, by, bz, bounds)):
        return False
    if len(geo[0]) == 0:
        return True
    query = geo[9]
    query[0] += 1
    qid = query[0]
    a = (ax, ay, az)
    d = (bx - ax, by - ay, bz - az)
    box_lo = (min(ax, bx), min(ay, by), min(az, bz))
    box_hi = (max(ax, bx), max(ay, by), max(az, bz))
    # Amanatides-Woo traversal of the bins from a's to b's
    cx, sx, tx, dx = _axis_start(a[0], d[0], bounds[0], size, nb[0])
    cy, sy, ty, dy = _axis_start(a[1], d[1], bounds[1], size, nb[1])
    cz, sz, tz, dz = _axis_start(a[2], d[2], bounds[2], size, nb[2])
    for _ in range(nb[0] + nb[1] + nb[2] + 3):
        if _bin_hits((cx * nb[1] + cy) * nb[2] + cz, a, d, box_lo, box_hi, geo, qid):
            return False
        if tx <= ty and tx <= tz:
            if tx > 1.0 or not 0 <= cx + sx < nb[0]:
                return True
            cx += sx
            tx += dx
        elif ty <= tz:
            if ty > 1.0 or not 0 <= cy + sy < nb[1]:
                return True
            cy += sy
            ty += dy
        else:
            if tz > 1.0 or not 0 <= cz + sz < nb[2]:
                return True
            cz += sz
            tz += dz
    return True


@njit(cache=True, inline="always")
def _axis_start(a, d, lo, size, n):
    """Along one axis: the first bin, the step, the segment parameter of the first bin face crossed, and
    the parameter increment between faces."""
    cell = min(max(int(math.floor((a - lo) / size)), 0), n - 1)
    if d > 0:
        return cell, 1, ((cell + 1) * size + lo - a) / d, size / d
    if d < 0:
        return cell, -1, (cell * size + lo - a) / d, -size / d
    return cell, 0, np.inf, np.inf


@njit(cache=True)
def batch_free(a, b, geo):
    out = np.empty(len(a), np.bool_)
    for i in range(len(a)):
        out[i] = segment_free(a[i, 0], a[i, 1], a[i, 2], b[i, 0], b[i, 1], b[i, 2], geo)
    return out


@njit(cache=True)
def _obstacle_distance(k, x, y, z, geo):
    """Euclidean distance from the point to obstacle k (0 inside)."""
    kind, s, edges, edge_start = geo[0], geo[1][k], geo[10], geo[11]
    if kind[k] == BOX:
        dx = max(s[0] - x, x - s[3], 0.0)
        dy = max(s[1] - y, y - s[4], 0.0)
        dz = max(s[2] - z, z - s[5], 0.0)
        return math.sqrt(dx * dx + dy * dy + dz * dz)
    if kind[k] == CYLINDER:
        dr = max(math.hypot(x - s[0], y - s[1]) - s[2], 0.0)
        dz = max(s[3] - z, z - s[4], 0.0)
        return math.hypot(dr, dz)
    dr = footprint_distance(x, y, edges, edge_start[k], edge_start[k + 1])
    dz = max(s[0] - z, z - s[1], 0.0)
    return math.hypot(dr, dz)


@njit(cache=True, inline="always")
def _box_distance2(box, x, y, z):
    bx = max(box[0] - x, x - box[3], 0.0)
    by = max(box[1] - y, y - box[4], 0.0)
    bz = max(box[2] - z, z - box[5], 0.0)
    return bx * bx + by * by + bz * bz


@njit(cache=True)
def near_box(lo, hi, geo, out):
    """The obstacles listed in the bins that the box [lo, hi] overlaps whose padded bounding boxes overlap it
    too, each once: their indices go to ``out[:n]``; returns n."""
    aabb, bounds, size, nb = geo[2], geo[3], geo[4], geo[5]
    start, items, stamp, query = geo[6], geo[7], geo[8], geo[9]
    query[0] += 1
    qid = query[0]
    b0 = np.empty(3, np.int64)
    b1 = np.empty(3, np.int64)
    for ax in range(3):
        b0[ax] = min(max(int(math.floor((lo[ax] - bounds[ax]) / size)), 0), nb[ax] - 1)
        b1[ax] = min(max(int(math.floor((hi[ax] - bounds[ax]) / size)), 0), nb[ax] - 1)
    n = 0
    for cx in range(b0[0], b1[0] + 1):
        for cy in range(b0[1], b1[1] + 1):
            for cz in range(b0[2], b1[2] + 1):
                b = (cx * nb[1] + cy) * nb[2] + cz
                for j in range(start[b], start[b + 1]):
                    k = items[j]
                    if stamp[k] == qid:
                        continue
                    stamp[k] = qid
                    box = aabb[k]
                    if not (box[3] < lo[0] or box[0] > hi[0] or box[4] < lo[1] or box[1] > hi[1]
                            or box[5] < lo[2] or box[2] > hi[2]):
                        out[n] = k
                        n += 1
    return n


@njit(cache=True)
def min_distance(p, geo):
    """Per point, the Euclidean distance to the nearest obstacle (0 inside; inf without obstacles).

    First the obstacles whose padded bounding boxes come within a bin's size of the point (``near_box``):
    every other one is farther than that, so a distance no larger is the answer; else every obstacle is
    tried. An obstacle whose padded bounding box is no nearer than the best so far is skipped (it cannot be
    nearer)."""
    aabb, size = geo[2], geo[4]
    n = len(geo[0])
    out = np.full(len(p), np.inf)
    near = np.empty(n, np.int64)
    lo = np.empty(3)
    hi = np.empty(3)
    for i in range(len(p)):
        x, y, z = p[i, 0], p[i, 1], p[i, 2]
        for ax in range(3):
            lo[ax], hi[ax] = p[i, ax] - size, p[i, ax] + size
        best = np.inf
        for j in range(near_box(lo, hi, geo, near)):
            k = near[j]
            if _box_distance2(aabb[k], x, y, z) < best * best:
                best = min(best, _obstacle_distance(k, x, y, z, geo))
        if not best <= size:
            for k in range(n):
                if _box_distance2(aabb[k], x, y, z) < best * best:
                    best = min(best, _obstacle_distance(k, x, y, z, geo))
        out[i] = best
    return out
