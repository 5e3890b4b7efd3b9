"""Continuous shortening of a collision-free polyline: the taut string through the same free space.

The grid path's waypoints (Algorithm 4) only ever turn at grid points, so a route that runs diagonally
among the obstacles keeps the staircase's detours. Four moves, each of which can only shorten the polyline
and keeps every leg free by the exact segment test, are repeated until the length stops falling:

1. **line-of-sight pruning**: from each kept vertex, jump to the farthest later vertex it sees;
2. **vertex relaxation** (Gauss-Seidel sweeps): each interior vertex v between its neighbours a and b moves
   along a few lines through it (towards the chord a-b, and along x, y and z, so that a vertex resting on an
   obstacle's edge or face can slide along it) to the point of that line that minimises |a - v| + |v - b|,
   or, where that point is not free, to the largest free fraction of the way there (halving the step). The
   sum is convex along a line, so every accepted move shortens;
3. **pair merging**: two neighbouring vertices become one where their outer legs, extended, meet, if that is
   free and shorter (two vertices straddling an obstacle's edge block each other's moves onto it);
4. **corner cutting**: a vertex whose neighbours do not see each other is replaced by two points on its legs
   as far from it as the cut between them stays free (triangle inequality: shorter), which lets a path that
   wraps around a cylinder gain the vertices it needs.

Where the map has soft threat areas, no move may add metres inside them. The moves test segments with the
compiled kernels of ``uavgso.collide``; the result is certified with ``World.segments_free`` (if it ever
disagreed, the input is returned unchanged). Deterministic: no random choices.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

from .collide import Obstacles, segment_free
from .geometry import EPS, World

FloatArray = NDArray[np.float64]

_HALVINGS = 20  # a blocked move retries at 1/2, 1/4, ... of the way, down to 2^-20
_MIN_CUT_M = 1e-3  # corners are not cut closer than this to the vertex
_CUT_GAIN = 1e-4  # nor for less than this share of the length (a wrap round a cylinder keeps few vertices)
_THREAT_SLACK_M = 1e-9
_DIRS = np.eye(3)  # lines a vertex slides along besides the one towards its chord: the axes


@njit(cache=True)
def _threat_len(ax, ay, az, bx, by, bz, threats):
    """Metres of the segment inside threat areas (the arithmetic of ``World.threat_length``)."""
    if len(threats) == 0:
        return 0.0
    dx, dy, dz = bx - ax, by - ay, bz - az
    length = math.sqrt(dx * dx + dy * dy + dz * dz)
    dd = dx * dx + dy * dy
    out = 0.0
    for k in range(len(threats)):
        cx, cy, r = threats[k, 0], threats[k, 1], threats[k, 2]
        fx, fy = ax - cx, ay - cy
        if dd == 0.0:
            out += length if math.sqrt(fx * fx + fy * fy) <= r + EPS else 0.0
            continue
        bb = (fx * dx + fy * dy) / dd
        disc = bb * bb - (fx * fx + fy * fy - r * r) / dd
        if disc <= 0.0:
            continue
        root = math.sqrt(disc)
        inside = min(max(-bb + root, 0.0), 1.0) - min(max(-bb - root, 0.0), 1.0)
        out += inside * length
    return out


@njit(cache=True, inline="always")
def _dist(p, i, q, j):
    dx, dy, dz = p[i, 0] - q[j, 0], p[i, 1] - q[j, 1], p[i, 2] - q[j, 2]
    return math.sqrt(dx * dx + dy * dy + dz * dz)


@njit(cache=True, inline="always")
def _free(p, i, q, j, geo):
    return segment_free(p[i, 0], p[i, 1], p[i, 2], q[j, 0], q[j, 1], q[j, 2], geo)


@njit(cache=True, inline="always")
def _threat(p, i, q, j, threats):
    return _threat_len(p[i, 0], p[i, 1], p[i, 2], q[j, 0], q[j, 1], q[j, 2], threats)


@njit(cache=True)
def prune(pts, geo, threats):
    """Greedy farthest-visible jumps (Algorithm 4's step 3), with the threat rule; legs stay free."""
    n = len(pts)
    along = np.zeros(n)
    for i in range(1, n):
        along[i] = along[i - 1] + _threat(pts, i - 1, pts, i, threats)
    keep = [0]
    i = 0
    while i < n - 1:
        j = n - 1
        while j > i + 1:
            if (_threat(pts, i, pts, j, threats) <= along[j] - along[i] + _THREAT_SLACK_M
                    and _free(pts, i, pts, j, geo)):
                break
            j -= 1
        keep.append(j)
        i = j
    out = np.empty((len(keep), 3))
    for k in range(len(keep)):
        out[k] = pts[keep[k]]
    return out


@njit(cache=True)
def _line_min(v, e, a, b):
    """t minimising |a - (v + t e)| + |(v + t e) - b| for a unit direction e (reflection about the line)."""
    ta = (a[0] - v[0]) * e[0] + (a[1] - v[1]) * e[1] + (a[2] - v[2]) * e[2]
    tb = (b[0] - v[0]) * e[0] + (b[1] - v[1]) * e[1] + (b[2] - v[2]) * e[2]
    ra = math.sqrt(max((a[0] - v[0]) ** 2 + (a[1] - v[1]) ** 2 + (a[2] - v[2]) ** 2 - ta * ta, 0.0))
    rb = math.sqrt(max((b[0] - v[0]) ** 2 + (b[1] - v[1]) ** 2 + (b[2] - v[2]) ** 2 - tb * tb, 0.0))
    if ra + rb <= 0.0:
        return min(max(0.0, min(ta, tb)), max(ta, tb))
    return ta + (tb - ta) * ra / (ra + rb)


@njit(cache=True)
def relax(pts, geo, threats, sweeps, tol):
    """Gauss-Seidel sweeps of the vertex moves (module docstring); ``pts`` is changed in place.

    Stops after ``sweeps`` sweeps or when a sweep shortens the polyline by less than ``tol`` metres;
    returns the number of sweeps made. A vertex is tried again only once it or a neighbour has moved.
    """
    n = len(pts)
    cand = np.empty((1, 3))
    e = np.empty(3)
    v = np.empty(3)
    active = np.ones(n, np.bool_)
    moved = np.zeros(n, np.bool_)
    for sweep in range(sweeps):
        gain = 0.0
        moved[:] = False
        for i in range(1, n - 1):
            if not active[i]:
                continue
            a, b = pts[i - 1], pts[i + 1]
            f0 = _dist(pts, i - 1, pts, i) + _dist(pts, i, pts, i + 1)
            t0 = _threat(pts, i - 1, pts, i, threats) + _threat(pts, i, pts, i + 1, threats)
            for m in range(1 + len(_DIRS)):
                v[:] = pts[i]
                if m == 0:  # towards the nearest point of the chord a-b
                    cx, cy, cz = b[0] - a[0], b[1] - a[1], b[2] - a[2]
                    cc = cx * cx + cy * cy + cz * cz
                    s = ((v[0] - a[0]) * cx + (v[1] - a[1]) * cy + (v[2] - a[2]) * cz) / cc if cc > 0 else 0.0
                    s = min(max(s, 0.0), 1.0)
                    e[0], e[1], e[2] = a[0] + s * cx - v[0], a[1] + s * cy - v[1], a[2] + s * cz - v[2]
                    norm = math.sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2])
                    if norm <= 1e-12:
                        continue
                    e /= norm
                else:
                    e[:] = _DIRS[m - 1]
                t = _line_min(v, e, a, b)
                if abs(t) <= 1e-12:
                    continue
                lam = 1.0
                for _ in range(_HALVINGS):
                    cand[0, 0], cand[0, 1], cand[0, 2] = v[0] + lam * t * e[0], v[1] + lam * t * e[1], \
                        v[2] + lam * t * e[2]
                    f = _dist(pts, i - 1, cand, 0) + _dist(cand, 0, pts, i + 1)
                    if f >= f0 - 1e-12:
                        lam *= 0.5
                        continue
                    if (_free(pts, i - 1, cand, 0, geo)
                            and _free(cand, 0, pts, i + 1, geo)
                            and _threat(pts, i - 1, cand, 0, threats) + _threat(cand, 0, pts, i + 1, threats)
                            <= t0 + _THREAT_SLACK_M):
                        gain += f0 - f
                        moved[i] = True
                        pts[i] = cand[0]
                        f0 = f
                        t0 = _threat(pts, i - 1, pts, i, threats) + _threat(pts, i, pts, i + 1, threats)
                        break
                    lam *= 0.5
        if gain < tol:
            return sweep + 1
        active[:] = moved
        active[1:] |= moved[:-1]
        active[:-1] |= moved[1:]
    return sweeps


@njit(cache=True)
def merge_pairs(pts, geo, threats):
    """Replace two neighbouring vertices by one where their outer legs, extended, nearly meet (the middle of
    the shortest segment between the two lines) and that is free and shorter: two vertices that straddle an
    obstacle's edge, each blocking the other's move onto it, become one on the edge."""
    n = len(pts)
    keep = np.ones(n, np.bool_)
    out = pts.copy()
    c = np.empty((1, 3))
    i = 1
    while i < n - 2:
        p0, p1, p2, p3 = out[i - 1], out[i], out[i + 1], out[i + 2]
        d1, d2, w = p1 - p0, p2 - p3, p0 - p3
        aa, bb, cc = d1 @ d1, d1 @ d2, d2 @ d2
        dd, ee = d1 @ w, d2 @ w
        den = aa * cc - bb * bb
        if den > 1e-12 * aa * cc:
            s1 = (bb * ee - cc * dd) / den
            s2 = (aa * ee - bb * dd) / den
            if s1 > 0.0 and s2 > 0.0:
                c[0] = 0.5 * ((p0 + s1 * d1) + (p3 + s2 * d2))
                old = _dist(out, i - 1, out, i) + _dist(out, i, out, i + 1) + _dist(out, i + 1, out, i + 2)
                new = _dist(out, i - 1, c, 0) + _dist(c, 0, out, i + 2)
                t_old = (_threat(out, i - 1, out, i, threats) + _threat(out, i, out, i + 1, threats)
                         + _threat(out, i + 1, out, i + 2, threats))
                if (new < old - 1e-12 and _free(out, i - 1, c, 0, geo) and _free(c, 0, out, i + 2, geo)
                        and _threat(out, i - 1, c, 0, threats) + _threat(c, 0, out, i + 2, threats)
                        <= t_old + _THREAT_SLACK_M):
                    out[i] = c[0]
                    out[i + 1] = c[0]
                    keep[i + 1] = False
                    i += 2
                    continue
        i += 1
    return out[keep].copy()


@njit(cache=True)
def cut_corners(pts, geo, threats, min_gain):
    """Replace each vertex whose neighbours do not see each other by the widest free cut of its corner,
    where that shortens the polyline by at least ``min_gain`` metres."""
    n = len(pts)
    out = np.empty((2 * n, 3))
    out[0] = pts[0]
    m = 1
    p = np.empty((2, 3))
    for i in range(1, n - 1):
        la, lb = _dist(pts, i - 1, pts, i), _dist(pts, i, pts, i + 1)
        s = 0.5 * min(la, lb)
        done = False
        if not _free(pts, i - 1, pts, i + 1, geo):
            while s >= _MIN_CUT_M:
                for k in range(3):
                    p[0, k] = pts[i, k] + s * (pts[i - 1, k] - pts[i, k]) / la
                    p[1, k] = pts[i, k] + s * (pts[i + 1, k] - pts[i, k]) / lb
                old = _threat(p, 0, pts, i, threats) + _threat(pts, i, p, 1, threats)
                if 2.0 * s - _dist(p, 0, p, 1) < min_gain:
                    break
                if (_free(p, 0, p, 1, geo)
                        and _threat(p, 0, p, 1, threats) <= old + _THREAT_SLACK_M):
                    out[m] = p[0]
                    out[m + 1] = p[1]
                    m += 2
                    done = True
                    break
                s *= 0.5
        if not done:
            out[m] = pts[i]
            m += 1
    out[m] = pts[n - 1]
    return out[:m + 1].copy()


def polyline_length(points: np.ndarray) -> float:
    """Total length of a polyline (n, 3)."""
    p = np.asarray(points, float)
    return float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1))) if len(p) > 1 else 0.0


def _threats(world: World) -> FloatArray:
    return np.array([[t.cx, t.cy, t.r] for t in world.threats], float).reshape(-1, 3)


def shorten(points: np.ndarray, world: World, *, rounds: int = 40, sweeps: int = 100,
            rel_tol: float = 1e-5) -> FloatArray:
    """The polyline through ``points`` (n, 3; every leg free) made as short as the moves allow.

    Never longer than the input, every leg free by ``World.segments_free``, the same first and last points.
    Stops when a round (relax, prune, merge pairs, cut corners, relax, prune) gains less than ``rel_tol`` of the length
    (plus 10 micrometres), or after ``rounds``. Should the result ever fail the reference test, the input
    is returned.
    """
    pts = np.ascontiguousarray(points, float)
    keep = np.ones(len(pts), dtype=bool)
    keep[1:] = np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-9
    pts = pts[keep]
    if len(pts) < 3:
        return pts.copy()
    obs = Obstacles.from_world(world)
    args = (obs.kernel, _threats(world))
    best = prune(pts, *args)
    best_len = polyline_length(best)
    for _ in range(rounds):
        tol = rel_tol * best_len + 1e-5
        trial = best.copy()
        relax(trial, *args, sweeps, 0.1 * tol)
        trial = cut_corners(merge_pairs(prune(trial, *args), *args), *args, _CUT_GAIN * best_len)
        relax(trial, *args, sweeps, 0.1 * tol)
        trial = prune(trial, *args)
        trial_len = polyline_length(trial)
        if trial_len >= best_len:
            break
        gain = best_len - trial_len
        best, best_len = trial, trial_len
        if gain < tol:
            break
    return best if world.path_free(best) else pts  # (never seen) the kernels and the reference disagreed
