"""Certification of piecewise quintic trajectories: exact maxima of their derivatives, dense clearance.

A trajectory segment of duration h is a quintic in Bernstein form with six control points. Its velocity,
acceleration and jerk are Bernstein polynomials too (degrees 4, 3, 2), whose control points follow from
differences of the position's. ``peak_norm`` finds the exact maximum of |B(tau)| on [0, 1] per segment (the
best of a grid, refined by bisection on every root of d|B|^2/dtau that is a maximum), and ``maxima``
collects speed, acceleration, jerk and the climb and descent speeds (the largest and smallest vertical
velocity) of a whole trajectory.

Clearance is checked by ``dense_samples`` and ``offending_segments``: samples at most ``spacing_m`` of arc
and 1 / rate_hz apart, dense enough that the curve stays within ``CHORD_TOL_M`` of the chords between them
(Bernstein derivative bounds), and every chord tested with ``World.segments_free``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .collide import Obstacles
from .geometry import World

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

_PEAK_GRID = 33  # tau grid per segment that brackets the maxima of |v|^2 and |a|^2
_BISECTIONS = 48  # locate each maximum to 2^-48 of a segment
CHORD_TOL_M = 1e-3  # the curve stays this close to the chords between its checked samples


def hermite_control_points(pos: FloatArray, vel: FloatArray, acc: FloatArray, h: FloatArray) -> FloatArray:
    """Bernstein control points (6, N-1, 3) of the quintics matching [pos, vel, acc] at both ends."""
    hh = h[:, None]
    p0, p1 = pos[:-1], pos[1:]
    v0, v1 = vel[:-1] * hh / 5.0, vel[1:] * hh / 5.0
    a0, a1 = acc[:-1] * hh**2 / 20.0, acc[1:] * hh**2 / 20.0
    return np.stack([p0, p0 + v0, p0 + 2 * v0 + a0, p1 - 2 * v1 + a1, p1 - v1, p1])


def bernstein_weights(degree: int, tau: FloatArray) -> FloatArray:
    """(degree+1, m) Bernstein basis values at tau."""
    k = np.arange(degree + 1)[:, None]
    binom = np.array([math.comb(degree, int(i)) for i in k[:, 0]], float)[:, None]
    return binom * tau[None, :] ** k * (1.0 - tau[None, :]) ** (degree - k)


def _bernstein_to_power(degree: int) -> FloatArray:
    """M with power coefficients a = M @ b (ascending powers of tau) of Bernstein coefficients b."""
    n = degree
    m = np.zeros((n + 1, n + 1))
    for j in range(n + 1):
        for k in range(j + 1):
            m[j, k] = math.comb(n, j) * math.comb(j, k) * (-1) ** (j - k)
    return m


def derivative_control_points(ctrl: FloatArray, h: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Bernstein control points of velocity (5, n, 3), acceleration (4, n, 3) and jerk (3, n, 3)."""
    hh = h[None, :, None]
    return (5.0 * np.diff(ctrl, axis=0) / hh, 20.0 * np.diff(ctrl, n=2, axis=0) / hh**2,
            60.0 * np.diff(ctrl, n=3, axis=0) / hh**3)


def _horner(coef: FloatArray, x: FloatArray) -> FloatArray:
    """Row-wise polynomial values: ``coef`` (m, D+1) ascending powers, ``x`` (m,) or (m, g)."""
    x = np.asarray(x)
    c = coef.reshape(coef.shape + (1,) * (x.ndim - 1))
    val = np.broadcast_to(c[:, -1], x.shape).copy()
    for k in range(coef.shape[1] - 2, -1, -1):
        val = val * x + c[:, k]
    return val


def peak_norm(ctrl: FloatArray) -> FloatArray:
    """Per-segment max over tau in [0, 1] of |B(tau)| for Bernstein control points (d+1, n, 3).

    |B|^2 is a polynomial: its maxima are the grid's best value or a root of the derivative where it
    changes sign from + to -, located by bisection (vectorised over all such brackets).
    """
    degree = len(ctrl) - 1
    a = np.einsum("jk,knx->nxj", _bernstein_to_power(degree), ctrl)  # (n, 3, d+1) ascending powers
    sq = np.zeros((a.shape[0], 2 * degree + 1))
    for i in range(degree + 1):
        sq[:, i:i + degree + 1] += np.einsum("nx,nxj->nj", a[:, :, i], a)
    dsq = sq[:, 1:] * np.arange(1, 2 * degree + 1)
    grid = np.broadcast_to(np.linspace(0.0, 1.0, _PEAK_GRID), (len(sq), _PEAK_GRID))
    best = np.max(_horner(sq, grid), axis=1)
    slope = _horner(dsq, grid)
    seg, cell = np.nonzero((slope[:, :-1] > 0) & (slope[:, 1:] <= 0))
    if len(seg):
        lo, hi = grid[seg, cell], grid[seg, cell + 1]
        coef = dsq[seg]
        for _ in range(_BISECTIONS):
            mid = 0.5 * (lo + hi)
            rising = _horner(coef, mid) > 0
            lo, hi = np.where(rising, mid, lo), np.where(rising, hi, mid)
        np.maximum.at(best, seg, _horner(sq[seg], 0.5 * (lo + hi)))
    return np.sqrt(np.maximum(best, 0.0))


def peak_component(ctrl: FloatArray, axis: int, sign: float) -> float:
    """Max over the whole trajectory of sign * B_axis(tau): the polynomial shifted above zero has the same
    maxima as its absolute value, so ``peak_norm`` finds them exactly."""
    c = sign * ctrl[:, :, axis]
    shift = float(np.max(np.abs(c))) + 1.0
    lifted = np.zeros(ctrl.shape)
    lifted[:, :, 0] = c + shift
    return float(np.max(peak_norm(lifted))) - shift


@dataclass(frozen=True)
class Maxima:
    """Exact maxima of a piecewise quintic trajectory."""

    speed: float
    accel: float
    jerk: float
    climb: float  # largest upward speed (0 if it never climbs)
    descent: float  # largest downward speed (0 if it never descends)


def maxima(ctrl: FloatArray, h: FloatArray) -> Maxima:
    """Speed, acceleration, jerk, climb and descent maxima of the quintics ``ctrl`` (6, n, 3) of durations h."""
    if len(h) == 0:
        return Maxima(0.0, 0.0, 0.0, 0.0, 0.0)
    dv, da, dj = derivative_control_points(ctrl, h)
    return Maxima(float(np.max(peak_norm(dv))), float(np.max(peak_norm(da))), float(np.max(peak_norm(dj))),
                  max(peak_component(dv, 2, 1.0), 0.0), max(peak_component(dv, 2, -1.0), 0.0))


@dataclass(frozen=True)
class Dense:
    """Dense samples of a piecewise curve: positions, the segment of each sample, and bounds on the arc
    length between neighbours and on the curve's distance from the chord joining them."""

    pos: FloatArray  # (S, 3)
    seg: IntArray  # (S,) segment of each sample; each segment's samples include both ends
    spacing_m: float
    chord_error_m: float


def dense_samples(ctrl: FloatArray, h: FloatArray, spacing_m: float, rate_hz: float) -> Dense:
    """Uniform tau samples per segment: <= spacing_m of arc, <= 1/rate_hz and <= CHORD_TOL_M of sagitta.

    Bernstein bounds on the derivatives: |dB/dtau| <= 5 max|c_{k+1} - c_k| bounds the arc between samples
    and |d2B/dtau2| <= 20 max|c_{k+2} - 2 c_{k+1} + c_k| bounds the distance of the curve from the chord
    between samples (dtau^2 / 8 of it), so checking the chords checks the curve to within that distance.
    """
    d1 = 5.0 * np.max(np.linalg.norm(np.diff(ctrl, axis=0), axis=2), axis=0)
    d2 = 20.0 * np.max(np.linalg.norm(np.diff(ctrl, n=2, axis=0), axis=2), axis=0)
    need = np.maximum.reduce([d1 / spacing_m, h * rate_hz, np.sqrt(d2 / (8.0 * CHORD_TOL_M))])
    n_int = np.maximum(np.ceil(need), 1).astype(np.int64)
    counts = n_int + 1
    seg = np.repeat(np.arange(len(h)), counts)
    first = np.cumsum(counts) - counts
    tau = (np.arange(len(seg)) - np.repeat(first, counts)) / np.repeat(n_int, counts)
    pos = np.einsum("ks,ksx->sx", bernstein_weights(5, tau), ctrl[:, seg, :])
    return Dense(pos, seg, float(np.max(d1 / n_int)), float(np.max(d2 / (8.0 * n_int**2))))


def offending_segments(dense: Dense, world: World, n_seg: int, fast: Obstacles | None = None) -> IntArray:
    """Segments with a consecutive sample pair that is not free.

    With ``fast`` (the world's inflated obstacles for the compiled kernels), a pair the kernels call free
    is free (they are the reference's tests grown by a nanometre); only the others go to the reference."""
    same = dense.seg[1:] == dense.seg[:-1]
    a, b = dense.pos[:-1][same], dense.pos[1:][same]
    if fast is None:
        bad = ~world.segments_free(a, b)
    else:
        bad = ~fast.segments_free(a, b)
        bad[bad] = ~world.segments_free(a[bad], b[bad])
    hits = np.bincount(dense.seg[:-1][same][bad], minlength=n_seg)
    return np.flatnonzero(hits)


def min_clearance(world: World, pos: FloatArray, fast: Obstacles | None = None) -> tuple[float, str]:
    """The smallest distance of the points to the raw obstacles, or to the bounds when there are none
    (with ``fast``, the raw obstacles for the compiled kernels, computed by them)."""
    if world.solids:
        return float(np.min(world.clearance(pos) if fast is None else fast.distance(pos))), "obstacles"
    extent = world.bounds_hi > world.bounds_lo  # a single-layer map has no bounds along its flat axis
    to_bounds = np.minimum(pos - world.bounds_lo, world.bounds_hi - pos)[:, extent]
    return float(max(np.min(to_bounds), 0.0)) if to_bounds.size else 0.0, "bounds"
