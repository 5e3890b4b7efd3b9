"""Obstacle shapes as closed sets: inflation, point containment, exact segment tests and distances.

Every test treats touching as a collision (docs/algorithm.md, "Geometry conventions"): a point on a surface is
inside, a segment that grazes a face hits. ``EPS`` absorbs floating-point noise in grid coordinates such
as ``0.1 * i``, always on the side of safety.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .spec import BoxSpec, CylinderSpec, MissionSpec, NoFlySpec, PrismSpec, ThreatSpec

EPS = 1e-7  # metres

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Box:
    """Axis-aligned box [lo, hi] (closed)."""

    lo: FloatArray
    hi: FloatArray

    def inflated(self, margin: float) -> "Box":
        return Box(self.lo - margin, self.hi + margin)

    def contains(self, p: FloatArray) -> NDArray[np.bool_]:
        p = np.atleast_2d(p)
        return np.all((p >= self.lo - EPS) & (p <= self.hi + EPS), axis=1)

    def distance(self, p: FloatArray) -> FloatArray:
        """Euclidean distance from each point to the box (0 inside)."""
        p = np.atleast_2d(p)
        excess = np.maximum(np.maximum(self.lo - p, p - self.hi), 0.0)
        return np.linalg.norm(excess, axis=1)

    def segments_hit(self, a: FloatArray, b: FloatArray) -> NDArray[np.bool_]:
        """Whether each closed segment a[k]-b[k] touches the box (slab method)."""
        a, b = np.atleast_2d(a), np.atleast_2d(b)
        d = b - a
        t0 = np.zeros(len(a))
        t1 = np.ones(len(a))
        ok = np.ones(len(a), dtype=bool)
        lo, hi = self.lo - EPS, self.hi + EPS
        for ax in range(3):
            da, pa = d[:, ax], a[:, ax]
            flat = np.abs(da) < 1e-15
            ok &= ~flat | ((pa >= lo[ax]) & (pa <= hi[ax]))
            with np.errstate(divide="ignore", invalid="ignore"):
                ta = (lo[ax] - pa) / da
                tb = (hi[ax] - pa) / da
            tmin = np.where(flat, -np.inf, np.minimum(ta, tb))
            tmax = np.where(flat, np.inf, np.maximum(ta, tb))
            t0 = np.maximum(t0, tmin)
            t1 = np.minimum(t1, tmax)
        return ok & (t0 <= t1)


@dataclass(frozen=True)
class Cylinder:
    """Vertical cylinder: centre (cx, cy), radius r, z in [z0, z1] (closed); ``label`` names a no-fly circle."""

    cx: float
    cy: float
    r: float
    z0: float
    z1: float
    label: str = ""

    def inflated(self, margin: float) -> "Cylinder":
        return Cylinder(self.cx, self.cy, self.r + margin, self.z0 - margin, self.z1 + margin, self.label)

    @property
    def lo(self) -> FloatArray:
        return np.array([self.cx - self.r, self.cy - self.r, self.z0])

    @property
    def hi(self) -> FloatArray:
        return np.array([self.cx + self.r, self.cy + self.r, self.z1])

    def contains(self, p: FloatArray) -> NDArray[np.bool_]:
        p = np.atleast_2d(p)
        rr = np.hypot(p[:, 0] - self.cx, p[:, 1] - self.cy)
        return (rr <= self.r + EPS) & (p[:, 2] >= self.z0 - EPS) & (p[:, 2] <= self.z1 + EPS)

    def distance(self, p: FloatArray) -> FloatArray:
        p = np.atleast_2d(p)
        dr = np.maximum(np.hypot(p[:, 0] - self.cx, p[:, 1] - self.cy) - self.r, 0.0)
        dz = np.maximum(np.maximum(self.z0 - p[:, 2], p[:, 2] - self.z1), 0.0)
        return np.hypot(dr, dz)

    def segments_hit(self, a: FloatArray, b: FloatArray) -> NDArray[np.bool_]:
        """Clip each segment to the z slab, then test the clipped part's 2D distance to the axis."""
        a, b = np.atleast_2d(a), np.atleast_2d(b)
        d = b - a
        dz = d[:, 2]
        flat = np.abs(dz) < 1e-15
        z0, z1 = self.z0 - EPS, self.z1 + EPS
        with np.errstate(divide="ignore", invalid="ignore"):
            ta = (z0 - a[:, 2]) / dz
            tb = (z1 - a[:, 2]) / dz
        t0 = np.where(flat, 0.0, np.maximum(0.0, np.minimum(ta, tb)))
        t1 = np.where(flat, 1.0, np.minimum(1.0, np.maximum(ta, tb)))
        in_slab = np.where(flat, (a[:, 2] >= z0) & (a[:, 2] <= z1), t0 <= t1)
        p0 = a[:, :2] + t0[:, None] * d[:, :2]
        p1 = a[:, :2] + t1[:, None] * d[:, :2]
        return in_slab & (_point_segment_distance_2d(np.array([self.cx, self.cy]), p0, p1) <= self.r + EPS)


@dataclass(frozen=True)
class Threat:
    """Soft circular threat area in the x-y plane (all heights): flyable at a cost."""

    cx: float
    cy: float
    r: float

    def contains(self, p: FloatArray) -> NDArray[np.bool_]:
        p = np.atleast_2d(p)
        return np.hypot(p[:, 0] - self.cx, p[:, 1] - self.cy) <= self.r + EPS


Solid = Box | Cylinder  # and uavgso.sites.prisms.Prism (buildings, no-fly zones), with the same methods


def _point_segment_distance_2d(c: FloatArray, p0: FloatArray, p1: FloatArray) -> FloatArray:
    d = p1 - p0
    dd = np.einsum("ij,ij->i", d, d)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(dd > 0, np.einsum("ij,ij->i", c - p0, d) / dd, 0.0)
    t = np.clip(t, 0.0, 1.0)
    return np.linalg.norm(p0 + t[:, None] * d - c, axis=1)


@dataclass(frozen=True)
class World:
    """The mission's geometry: solid obstacles (raw and inflated), soft threats, and the bounds."""

    solids: tuple[Solid, ...]
    inflated: tuple[Solid, ...]
    threats: tuple[Threat, ...]
    bounds_lo: FloatArray
    bounds_hi: FloatArray
    margin: float

    @classmethod
    def from_spec(cls, spec: MissionSpec, margin: float | None = None) -> "World":
        """The mission's world with obstacles inflated by ``margin`` (default: the planning margin, i.e. the
        safety margin plus any flight corridor; flights check their track against the safety margin)."""
        solids: list[Solid] = []
        threats: list[Threat] = []
        for ob in spec.obstacles:
            if isinstance(ob, BoxSpec):
                solids.append(Box(np.array(ob.min, float), np.array(ob.max, float)))
            elif isinstance(ob, CylinderSpec):
                solids.append(Cylinder(ob.center[0], ob.center[1], ob.radius_m, ob.z[0], ob.z[1]))
            elif isinstance(ob, ThreatSpec):
                threats.append(Threat(ob.center[0], ob.center[1], ob.radius_m))
            elif isinstance(ob, (PrismSpec, NoFlySpec)):
                from .sites.prisms import site_solid  # lazy: shapely only where a mission has sites

                solids.append(site_solid(ob))
        m = spec.planning_margin_m if margin is None else float(margin)
        if spec.is_site:
            from .sites.prisms import inflate_all  # a thousand footprints buffered in one call

            inflated = inflate_all(solids, m)
        else:
            inflated = tuple(s.inflated(m) for s in solids)
        return cls(tuple(solids), inflated, tuple(threats),
                   np.array(spec.bounds.min, float), np.array(spec.bounds.max, float), m)

    def _members(self, raw: bool = False) -> tuple[tuple, object]:
        """The inflated (``raw``: the given) solids other than prisms, and the prisms in one spatial index
        (``uavgso.sites.prisms.PrismIndex``; None without prisms), for the tests below. Made once per world
        and kept with it (it is frozen)."""
        cache = self.__dict__.setdefault("_members_cache", {})
        if raw not in cache:
            solids = self.solids if raw else self.inflated
            prisms = [s for s in solids if hasattr(s, "edges")]
            index = None
            if prisms:
                from .sites.prisms import PrismIndex

                index = PrismIndex(prisms)
            cache[raw] = (tuple(s for s in solids if not hasattr(s, "edges")), index)
        return cache[raw]

    def in_bounds(self, p: FloatArray) -> NDArray[np.bool_]:
        p = np.atleast_2d(p)
        return np.all((p >= self.bounds_lo - EPS) & (p <= self.bounds_hi + EPS), axis=1)

    def points_free(self, p: FloatArray) -> NDArray[np.bool_]:
        """Points inside the bounds and strictly outside every inflated obstacle."""
        p = np.atleast_2d(np.asarray(p, float))
        free = self.in_bounds(p)
        others, prisms = self._members()
        for s in others:
            free &= ~s.contains(p)
        if prisms is not None:
            free &= ~prisms.contains(p)
        return free

    def segments_free(self, a: FloatArray, b: FloatArray) -> NDArray[np.bool_]:
        """Closed segments a[k]-b[k] that stay in the (convex) bounds and touch no inflated obstacle."""
        a = np.atleast_2d(np.asarray(a, float))
        b = np.atleast_2d(np.asarray(b, float))
        free = self.in_bounds(a) & self.in_bounds(b)
        others, prisms = self._members()
        for s in others:
            free &= ~s.segments_hit(a, b)
        if prisms is not None:
            free &= ~prisms.segments_hit(a, b)
        return free

    def path_free(self, points: FloatArray) -> bool:
        """Whether the polyline through ``points`` is collision-free."""
        points = np.atleast_2d(np.asarray(points, float))
        if len(points) == 1:
            return bool(self.points_free(points)[0])
        return bool(np.all(self.segments_free(points[:-1], points[1:])))

    def inside_inflated(self, p: FloatArray) -> NDArray[np.bool_]:
        """Points inside some inflated obstacle (bounds are not checked)."""
        p = np.atleast_2d(np.asarray(p, float))
        hit = np.zeros(len(p), dtype=bool)
        others, prisms = self._members()
        for s in others:
            hit |= s.contains(p)
        if prisms is not None:
            hit |= prisms.contains(p)
        return hit

    def clearance(self, p: FloatArray) -> FloatArray:
        """Distance from each point to the nearest raw (uninflated) obstacle; inf with no obstacles."""
        p = np.atleast_2d(np.asarray(p, float))
        out = np.full(len(p), np.inf)
        others, prisms = self._members(raw=True)
        for s in others:
            out = np.minimum(out, s.distance(p))
        if prisms is not None:
            out = np.minimum(out, prisms.distance(p))
        return out

    def threat_length(self, a: FloatArray, b: FloatArray) -> FloatArray:
        """Metres of each segment a[k]-b[k] inside threat areas (summed per threat; x-y chord, 3-D length)."""
        a = np.atleast_2d(np.asarray(a, float))
        b = np.atleast_2d(np.asarray(b, float))
        d = b - a
        length = np.linalg.norm(d, axis=1)
        out = np.zeros(len(a))
        dd = np.einsum("ij,ij->i", d[:, :2], d[:, :2])
        for t in self.threats:
            f = a[:, :2] - np.array([t.cx, t.cy])
            with np.errstate(divide="ignore", invalid="ignore"):
                bb = np.einsum("ij,ij->i", f, d[:, :2]) / dd
                disc = bb * bb - (np.einsum("ij,ij->i", f, f) - t.r * t.r) / dd
            root = np.sqrt(np.maximum(disc, 0.0))
            inside = np.clip(-bb + root, 0.0, 1.0) - np.clip(-bb - root, 0.0, 1.0)
            vertical = dd == 0  # no x-y motion: all in or all out
            inside = np.where(vertical, t.contains(a).astype(float), np.where(disc > 0, inside, 0.0))
            out += inside * length
        return out

    def threat_mask(self, p: FloatArray) -> NDArray[np.bool_]:
        p = np.atleast_2d(np.asarray(p, float))
        m = np.zeros(len(p), dtype=bool)
        for t in self.threats:
            m |= t.contains(p)
        return m
