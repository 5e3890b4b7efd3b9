"""The smooth trajectory's geometric curve: a quintic B-spline that rounds the flight path's corners.

The control polygon is the flight path itself, plus, on each leg, two points ``h`` and ``2 h`` from each of
its ends, where ``h`` is the end corner's reach (points that would cross the leg's middle are left out, so a
run of short legs is rounded as one bend). A clamped quintic B-spline on a uniform knot vector then runs
straight along each leg (six collinear control points in a row), starts at the first point and ends at the
last along their legs, and bends inside each corner, within the convex hull of the control points near it.
It is C4 in its parameter, so its curvature and the derivative of its curvature are continuous: a vehicle
on it at a continuous speed has continuous acceleration and bounded jerk.

``Curve`` tabulates the arc length and, per sample, the differential quantities the time law needs: the unit
tangent T, the curvature vector C'' (length the curvature), and C''' (derivatives by arc length), from the
spline's exact derivatives. ``point_at`` inverts the arc length by Newton's method, to rounding.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import BSpline

FloatArray = NDArray[np.float64]

DEGREE = 5
_GAUSS_X, _GAUSS_W = np.polynomial.legendre.leggauss(8)
_SPAN_SAMPLES = 16  # arc-length table points per knot span
_NEWTON_STEPS = 30


def control_polygon(points: FloatArray, reach: FloatArray) -> FloatArray:
    """The flight path with points ``reach[i]`` and ``2 reach[i]`` from each interior corner i along its legs
    (only those short of the leg's middle)."""
    pts = np.asarray(points, float)
    out = [pts[0]]
    for i in range(len(pts) - 1):
        a, b = pts[i], pts[i + 1]
        length = float(np.linalg.norm(b - a))
        u = (b - a) / length
        inner = [a + k * reach[i] * u for k in (1, 2) if 0 < i and k * reach[i] < 0.5 * length]
        inner += [b - k * reach[i + 1] * u for k in (2, 1) if i + 1 < len(pts) - 1 and k * reach[i + 1] < 0.5 * length]
        out += inner + [b]
    return np.array(out)


@dataclass(frozen=True)
class Curve:
    """A clamped quintic B-spline through its control polygon's ends, with its arc-length table."""

    spline: BSpline
    u: FloatArray  # parameter samples, increasing from 0 to 1
    s: FloatArray  # arc length at each sample

    @classmethod
    def from_polygon(cls, ctrl: FloatArray) -> "Curve":
        ctrl = np.asarray(ctrl, float)
        n = len(ctrl)
        if n < DEGREE + 1:  # too few to clamp a quintic: the same straight or bent path, more points on it
            ctrl = _densify(ctrl, DEGREE + 1)
            n = len(ctrl)
        inner = np.linspace(0.0, 1.0, n - DEGREE + 1)
        knots = np.concatenate([np.zeros(DEGREE), inner, np.ones(DEGREE)])
        spline = BSpline(knots, ctrl, DEGREE)
        u = np.unique(np.concatenate([np.linspace(a, b, _SPAN_SAMPLES + 1) for a, b in zip(inner[:-1], inner[1:])]))
        return cls(spline, u, np.concatenate([[0.0], np.cumsum(_arc(spline, u[:-1], u[1:]))]))

    @property
    def length(self) -> float:
        return float(self.s[-1])

    def param_at(self, s: FloatArray) -> FloatArray:
        """Spline parameters at arc lengths ``s`` (clipped to [0, length])."""
        s = np.clip(np.asarray(s, float), 0.0, self.length)
        j = np.clip(np.searchsorted(self.s, s, side="right") - 1, 0, len(self.u) - 2)
        lo, hi = self.u[j], self.u[j + 1]
        u = lo + (hi - lo) * (s - self.s[j]) / np.maximum(self.s[j + 1] - self.s[j], 1e-300)
        d1 = self.spline.derivative(1)
        todo = np.arange(len(u))
        for _ in range(_NEWTON_STEPS):
            err = self.s[j[todo]] + _arc(self.spline, lo[todo], u[todo]) - s[todo]
            speed = np.linalg.norm(d1(u[todo]), axis=1)
            u[todo] = np.clip(u[todo] - err / np.maximum(speed, 1e-300), lo[todo], hi[todo])
            todo = todo[np.abs(err) >= 1e-13 * (1.0 + self.length)]
            if not len(todo):
                break
        return u

    def frames(self, u: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Position, T = C', C'' and C''' (derivatives by arc length) at parameters ``u``: (m, 3) each."""
        r0, r1, r2, r3 = (self.spline.derivative(k)(u) if k else self.spline(u) for k in range(4))
        speed = np.linalg.norm(r1, axis=1)[:, None]
        t = r1 / speed
        tr2 = np.einsum("ij,ij->i", t, r2)[:, None]
        q = r2 - tr2 * t  # the part of r'' across the tangent
        t_u = q / speed
        q_u = r3 - (np.einsum("ij,ij->i", t_u, r2) + np.einsum("ij,ij->i", t, r3))[:, None] * t - tr2 * t_u
        c2 = q / speed**2
        c3 = (q_u / speed**2 - 2.0 * q * tr2 / speed**3) / speed
        return r0, t, c2, c3


def _arc(spline: BSpline, a: FloatArray, b: FloatArray) -> FloatArray:
    """Arc length between parameters a and b (Gauss-Legendre, 8 points)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    mid, half = 0.5 * (a + b), 0.5 * (b - a)
    x = mid[..., None] + half[..., None] * _GAUSS_X
    speed = np.linalg.norm(spline.derivative(1)(x.ravel()), axis=1).reshape(x.shape)
    return half * (speed @ _GAUSS_W)


def _densify(ctrl: FloatArray, n: int) -> FloatArray:
    """At least ``n`` points on the polygon: its longest legs split until there are."""
    pts = list(ctrl)
    while len(pts) < n:
        d = [float(np.linalg.norm(pts[k + 1] - pts[k])) for k in range(len(pts) - 1)]
        k = int(np.argmax(d))
        pts.insert(k + 1, 0.5 * (pts[k] + pts[k + 1]))
    return np.array(pts)
