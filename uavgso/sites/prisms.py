"""Vertical prisms with polygon footprints (buildings, no-fly zones): a solid beside ``uavgso.geometry``'s
boxes and cylinders, with the same exact tests, on shapely 2's polygon geometry.

A prism is a polygon footprint in x, y (holes allowed: a courtyard is open from above) between heights z0
and z1, a closed set. As for boxes and cylinders, touching is a collision and every test is grown by ``EPS``.
Inflating by a margin grows the footprint by it (shapely's mitred buffer, which holds every point within the
margin of the footprint, and at sharp corners a little more: on the side of safety) and the height range by
it both ways. A no-fly zone is a prism over every height a vehicle flies (``FULL_HEIGHT``).

These are the reference tests (``World.segments_free`` and friends); the searches use the compiled copies in
``uavgso.collide``, which treat a prism as its z range and the edges of its rings.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry import Polygon

from ..geometry import EPS, Cylinder

if TYPE_CHECKING:
    from ..spec import NoFlySpec, PrismSpec

FloatArray = NDArray[np.float64]

FULL_HEIGHT = (-1.0e4, 1.0e5)  # metres: a no-fly zone's z range, every height a vehicle flies and more
MITRE_LIMIT = 2.0  # a corner's mitre reaches at most this many margins from it (>= 1: still contains the disc)


@dataclass(frozen=True, eq=False)
class Prism:
    """Footprint ``polygon`` (ENU x, y) from ``z0`` to ``z1`` (closed); ``label`` names where it came from
    (file and feature), ``kind`` is ``building`` or ``no_fly``."""

    polygon: Polygon
    z0: float
    z1: float
    label: str = ""
    kind: str = "building"
    lo: FloatArray = field(init=False, repr=False)
    hi: FloatArray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        x0, y0, x1, y1 = self.polygon.bounds
        object.__setattr__(self, "lo", np.array([x0, y0, self.z0], float))
        object.__setattr__(self, "hi", np.array([x1, y1, self.z1], float))
        shapely.prepare(self.polygon)

    def inflated(self, margin: float) -> "Prism":
        if margin <= 0:
            return Prism(self.polygon, self.z0 - margin, self.z1 + margin, self.label, self.kind)
        grown = self.polygon.buffer(margin, join_style="mitre", mitre_limit=MITRE_LIMIT)
        return Prism(grown, self.z0 - margin, self.z1 + margin, self.label, self.kind)

    def _near_box(self, lo: FloatArray, hi: FloatArray) -> NDArray[np.bool_]:
        """Which 2-D boxes [lo, hi] (n, 2) come within EPS of the footprint's bounding box."""
        return np.all((hi >= self.lo[:2] - EPS) & (lo <= self.hi[:2] + EPS), axis=1)

    def _misses(self, lo: FloatArray, hi: FloatArray) -> bool:
        """Whether the box [lo, hi] (3,) lies farther than EPS from the prism's bounding box (quick out)."""
        return bool(np.any(hi < self.lo - EPS) or np.any(lo > self.hi + EPS))

    def contains(self, p: FloatArray) -> NDArray[np.bool_]:
        p = np.atleast_2d(p)
        if not len(p) or self._misses(p.min(axis=0), p.max(axis=0)):
            return np.zeros(len(p), dtype=bool)
        out = (p[:, 2] >= self.z0 - EPS) & (p[:, 2] <= self.z1 + EPS) & self._near_box(p[:, :2], p[:, :2])
        if np.any(out):
            out[out] = shapely.dwithin(self.polygon, shapely.points(p[out, :2]), EPS)
        return out

    def distance(self, p: FloatArray) -> FloatArray:
        """Euclidean distance from each point to the prism (0 inside)."""
        p = np.atleast_2d(p)
        dr = shapely.distance(self.polygon, shapely.points(p[:, :2]))
        dz = np.maximum(np.maximum(self.z0 - p[:, 2], p[:, 2] - self.z1), 0.0)
        return np.hypot(dr, dz)

    def segments_hit(self, a: FloatArray, b: FloatArray) -> NDArray[np.bool_]:
        """Clip each segment to the z slab, then test the clipped part's 2-D distance to the footprint."""
        a, b = np.atleast_2d(a), np.atleast_2d(b)
        if not len(a) or self._misses(np.minimum(a.min(axis=0), b.min(axis=0)),
                                      np.maximum(a.max(axis=0), b.max(axis=0))):
            return np.zeros(len(a), dtype=bool)
        hit, p0, p1 = _clip_to_slabs(a, b, np.full(len(a), self.z0), np.full(len(a), self.z1))
        hit &= self._near_box(np.minimum(p0, p1), np.maximum(p0, p1))
        if np.any(hit):
            hit[hit] = shapely.dwithin(self.polygon, _shapes(p0[hit], p1[hit]), EPS)
        return hit

    def edges(self) -> FloatArray:
        """The footprint's ring edges as rows (x0, y0, x1, y1): the outer ring and every hole."""
        rings = [self.polygon.exterior, *self.polygon.interiors]
        return np.concatenate([np.column_stack([c[:-1], c[1:]]) for c in
                               (np.asarray(r.coords, float)[:, :2] for r in rings)])


def polygon_problem(polygon: Polygon) -> str | None:
    """Why a footprint is not a valid polygon (shapely's reason: a self-intersection and where), or None."""
    if polygon.is_valid:
        return None if polygon.area > 0 else "it has no area"
    reason = shapely.is_valid_reason(polygon)
    where = re.search(r"\[(\S+) (\S+)\]", reason)
    if where is None:
        return reason
    return f"{reason[:where.start()]} at ({float(where.group(1)):.7g}, {float(where.group(2)):.7g})"


def footprint(ring: Sequence[Sequence[float]], holes: Sequence[Sequence[Sequence[float]]] = ()) -> Polygon:
    """A polygon from an outer ring and holes of (x, y) points (a ring may repeat its first point)."""
    return Polygon(ring, list(holes))


def site_solid(ob: "PrismSpec | NoFlySpec") -> "Prism | Cylinder":
    """The solid of a prism or no-fly obstacle of a mission file (a no-fly circle is a cylinder)."""
    from ..spec import NoFlySpec

    label = ob.source or ""
    if isinstance(ob, NoFlySpec):
        if ob.polygon is None:
            assert ob.center is not None and ob.radius_m is not None
            return Cylinder(ob.center[0], ob.center[1], ob.radius_m, *FULL_HEIGHT, label)
        return Prism(footprint(ob.polygon, ob.holes), *FULL_HEIGHT, label, "no_fly")
    return Prism(footprint(ob.footprint, ob.holes), ob.z[0], ob.z[1], label)


def _clip_to_slabs(a: FloatArray, b: FloatArray, z0: FloatArray, z1: FloatArray):
    """Per segment a-b and z range [z0, z1] (grown by EPS): whether some part lies in the range, and the 2-D
    ends of that part."""
    d = b - a
    dz = d[:, 2]
    flat = np.abs(dz) < 1e-15
    lo, hi = z0 - EPS, z1 + EPS
    with np.errstate(divide="ignore", invalid="ignore"):
        ta = (lo - a[:, 2]) / dz
        tb = (hi - a[:, 2]) / dz
    t0 = np.where(flat, 0.0, np.maximum(0.0, np.minimum(ta, tb)))
    t1 = np.where(flat, 1.0, np.minimum(1.0, np.maximum(ta, tb)))
    some = np.where(flat, (a[:, 2] >= lo) & (a[:, 2] <= hi), t0 <= t1)
    return some, a[:, :2] + t0[:, None] * d[:, :2], a[:, :2] + t1[:, None] * d[:, :2]


def _shapes(p0: FloatArray, p1: FloatArray) -> np.ndarray:
    """2-D segments p0-p1 as shapely geometries (points where they have no length)."""
    point = np.all(p0 == p1, axis=1)
    out = np.empty(len(p0), dtype=object)
    out[point] = shapely.points(p0[point])
    out[~point] = shapely.linestrings(np.stack([p0[~point], p1[~point]], axis=1))
    return out


class PrismIndex:
    """Many prisms in one shapely STRtree, for the reference tests of a World (``uavgso.geometry``) over a
    site's thousand buildings: the same exact tests as ``Prism``'s, made only for the (item, prism) pairs
    whose 2-D bounding boxes come within EPS of each other."""

    def __init__(self, prisms: Sequence[Prism]) -> None:
        self.polygons = np.array([p.polygon for p in prisms], dtype=object)
        self.z0 = np.array([p.z0 for p in prisms], float)
        self.z1 = np.array([p.z1 for p in prisms], float)
        self.tree = shapely.STRtree(self.polygons)

    def _pairs(self, lo: FloatArray, hi: FloatArray) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        boxes = shapely.box(lo[:, 0] - EPS, lo[:, 1] - EPS, hi[:, 0] + EPS, hi[:, 1] + EPS)
        i, k = self.tree.query(boxes)
        return i.astype(np.int64), k.astype(np.int64)

    def contains(self, p: FloatArray) -> NDArray[np.bool_]:
        """Points inside (or within EPS of) some prism."""
        i, k = self._pairs(p[:, :2], p[:, :2])
        ok = (p[i, 2] >= self.z0[k] - EPS) & (p[i, 2] <= self.z1[k] + EPS)
        i, k = i[ok], k[ok]
        out = np.zeros(len(p), dtype=bool)
        out[i[shapely.dwithin(shapely.points(p[i, :2]), self.polygons[k], EPS)]] = True
        return out

    def segments_hit(self, a: FloatArray, b: FloatArray) -> NDArray[np.bool_]:
        """Segments that touch some prism."""
        i, k = self._pairs(np.minimum(a[:, :2], b[:, :2]), np.maximum(a[:, :2], b[:, :2]))
        some, p0, p1 = _clip_to_slabs(a[i], b[i], self.z0[k], self.z1[k])
        i, k, p0, p1 = i[some], k[some], p0[some], p1[some]
        out = np.zeros(len(a), dtype=bool)
        out[i[shapely.dwithin(_shapes(p0, p1), self.polygons[k], EPS)]] = True
        return out

    def distance(self, p: FloatArray) -> FloatArray:
        """Per point, the distance to the nearest prism: the 2-D nearest footprint bounds it from above, and
        every footprint within that bound in 2-D is measured."""
        out = np.full(len(p), np.inf)
        if not len(p):
            return out
        pts = shapely.points(p[:, :2])
        (i, k), d2 = self.tree.query_nearest(pts, return_distance=True, all_matches=False)
        dz = np.maximum(np.maximum(self.z0[k] - p[i, 2], p[i, 2] - self.z1[k]), 0.0)
        bound = np.full(len(p), np.inf)
        bound[i] = np.hypot(d2, dz) * (1 + 1e-9) + 1e-9  # with room for GEOS's own rounding of d2
        i, k = self.tree.query(pts, predicate="dwithin", distance=bound)
        dr = shapely.distance(pts[i], self.polygons[k])
        dz = np.maximum(np.maximum(self.z0[k] - p[i, 2], p[i, 2] - self.z1[k]), 0.0)
        np.minimum.at(out, i, np.hypot(dr, dz))
        return out


def inflate_all(solids: Sequence, margin: float) -> tuple:
    """Every solid inflated by ``margin``, the prisms' footprints buffered in one shapely call."""
    prisms = [k for k, s in enumerate(solids) if isinstance(s, Prism)]
    out = [s if isinstance(s, Prism) else s.inflated(margin) for s in solids]
    if margin > 0 and prisms:
        grown = shapely.buffer(np.array([solids[k].polygon for k in prisms], dtype=object), margin,
                               join_style="mitre", mitre_limit=MITRE_LIMIT)
        for k, poly in zip(prisms, grown):
            s = solids[k]
            out[k] = Prism(poly, s.z0 - margin, s.z1 + margin, s.label, s.kind)
    else:
        for k in prisms:
            out[k] = solids[k].inflated(margin)
    return tuple(out)
