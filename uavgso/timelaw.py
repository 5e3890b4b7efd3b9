"""A near time-optimal, jerk-limited motion along a curve, from rest to rest, within speed caps.

The vehicle moves along a curve C(s) (s its arc length; T = C', C'', C''' by arc length) with speed v = s',
tangential acceleration a = s'' and its derivative j = s'''. Its acceleration and jerk in space are

    acc  = a T + v^2 C''                                   |acc|^2 = a^2 + v^4 k^2        (k = |C''|)
    jerk = j T + 3 v a C'' + v^3 C'''                      |jerk|^2 = (j - v^3 k^2)^2 + |n|^2,
    n    = 3 v a C'' + v^3 (C''' + k^2 T),                 |n|^2 = 9 v^2 a^2 k^2 + 6 v^4 a (C''.C''') + v^6 w2

(w2 = |C''' + k^2 T|^2, as C'''.T = -k^2). The caller's tables give, per arc length, the speed cap (travel
speed, the climb and descent speeds along the tangent, v^2 k <= NORMAL_SHARE A and v^3 |C'''| <= JERK_SHARE
J); |a| is bounded by what v^2 k leaves of A and by 3 v |a| k <= ACCEL_JERK_SHARE J, so that a state within
the limits keeps |acc| <= A and its jerk interval [v^3 k^2 - R, v^3 k^2 + R], R^2 = J^2 - |n|^2, holds j = 0
(JERK_SHARE + ACCEL_JERK_SHARE <= 1): the tangential acceleration can always be held.

The law is greedy with a guarantee, in steps of ``dt`` with constant j: each step takes the largest j
(bisection) after which the hardest stop, simulated with the same limits, stays under the caps and ends
before the curve does. That is the time-optimal policy of a jerk-limited double integrator (accelerate as
hard as possible as long as braking in time remains possible), and it never strands itself: the first step of
a safe state's simulated stop is itself a safe step. The last step is the exact tail, j = a^2 / (2 v), that
brings v and a to zero together. Deterministic.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

NORMAL_SHARE = 0.9  # of the acceleration limit the curvature alone may take (a speed cap)
JERK_SHARE = 0.6  # of the jerk limit v^3 |C'''| may take (a speed cap)
ACCEL_JERK_SHARE = 0.35  # of the jerk limit 3 v |a| k may take (a bound on |a|)
_BISECTIONS = 14
_LOOKAHEAD = 8  # points ahead where a simulated stop checks the bound on |a|
_END_TOL_M = 1e-6


@dataclass(frozen=True)
class Tables:
    """Per-sample limits and curve quantities on a uniform arc-length grid s = k ds."""

    ds: float
    cap: FloatArray  # speed cap
    kappa: FloatArray  # |C''|
    cdot: FloatArray  # C''.C'''
    w2: FloatArray  # |C''' + k^2 T|^2


@dataclass(frozen=True)
class Motion:
    """Knot times and the state (s, v, a) at each: one constant-j step between knots."""

    t: FloatArray
    s: FloatArray
    v: FloatArray
    a: FloatArray


@njit(cache=True, inline="always")
def _at(table, ds, s, pick_max):
    """Table value at s: the larger (or smaller) of the two grid neighbours, to stay on the safe side."""
    k = min(max(int(s / ds), 0), len(table) - 2)
    return max(table[k], table[k + 1]) if pick_max else min(table[k], table[k + 1])


@njit(cache=True, inline="always")
def _a_bound(s, v, ds, kappa, acc, jerk):
    """The bound on |a| at arc length s and speed v: what the normal acceleration v^2 k leaves of ``acc``,
    and 3 v |a| k <= ACCEL_JERK_SHARE ``jerk`` (both looser at lower speed)."""
    k = _at(kappa, ds, s, True)
    bound = np.sqrt(max(acc * acc - (v * v * k) ** 2, 0.0))
    return min(bound, ACCEL_JERK_SHARE * jerk / (3.0 * v * k)) if v * k > 0.0 else bound


@njit(cache=True)
def _limits(s, v, a, ds, cap, kappa, cdot, w2, acc, jerk):
    """(cap, bound on |a|, lowest j, highest j) at state (s, v, a), exact at this state: j within what the
    jerk across the tangent, |n|, leaves of ``jerk``."""
    k = _at(kappa, ds, s, True)
    g = cdot[min(max(int(s / ds), 0), len(cdot) - 1)]
    n2 = 9.0 * v * v * a * a * k * k + 6.0 * v ** 4 * a * g + v ** 6 * _at(w2, ds, s, True)
    r = np.sqrt(max(jerk * jerk - n2, 0.0))
    centre = v ** 3 * k * k
    return _at(cap, ds, s, False), _a_bound(s, v, ds, kappa, acc, jerk), centre - r, centre + r


@njit(cache=True, inline="always")
def _step(s, v, a, j, h):
    return s + v * h + a * h * h / 2.0 + j * h ** 3 / 6.0, v + a * h + j * h * h / 2.0, a + j * h


@njit(cache=True, inline="always")
def _within(v, a, cap, a_max):
    """Speed and acceleration within their limits (at the knots; the certification checks in between)."""
    return v <= cap * (1.0 + 1e-9) + 1e-12 and abs(a) <= a_max * (1.0 + 1e-6) + 1e-9


@njit(cache=True, inline="always")
def _clamped(a, a_lo, a_hi, j_lo, j_hi, dt):
    """The j range that keeps the next acceleration within [a_lo, a_hi] (more j is then never safer)."""
    lo = min(max(j_lo, (a_lo - a) / dt), j_hi)
    return lo, max(min(j_hi, (a_hi - a) / dt), lo)


@njit(cache=True, inline="always")
def _stop_jerk(s, v, a, a_max, j_lo, j_hi, dt, ds, cap, kappa, acc, jerk):
    """The simulated stop's j: the lowest, down to braking no harder than the bound on |a| anywhere within
    the next 2 acc / jerk seconds at this speed (or the cap there, if lower: the stop will not be faster),
    so that the stop never runs into a tighter bound faster than the jerk limit lets it ease off."""
    brake = a_max
    horizon = 2.0 * acc / jerk
    for i in range(1, _LOOKAHEAD + 1):
        ahead = s + v * horizon * i / _LOOKAHEAD
        brake = min(brake, _a_bound(ahead, min(v, _at(cap, ds, ahead, False)), ds, kappa, acc, jerk))
    return _clamped(a, -brake, a_max, j_lo, j_hi, dt)[0]


@njit(cache=True)
def _can_stop(s, v, a, s_end, dt, ds, cap, kappa, cdot, w2, acc, jerk):
    """Whether the hardest stop from (s, v, a) stays within the limits and ends by s_end.

    It brakes with the lowest j down to the lowest acceleration and holds it there; when one more such
    step would leave no j within the limit that stops at v = a = 0 together, it ends with the exact tail
    (j = a^2 / (2 v), over a distance -2 v^2 / (3 a))."""
    for _ in range(1_000_000):
        c, a_max, j_lo, j_hi = _limits(s, v, a, ds, cap, kappa, cdot, w2, acc, jerk)
        if not _within(v, a, c, a_max) or s > s_end + _END_TOL_M:
            return False
        if v <= 0.0:
            return a >= 0.0
        lo = _stop_jerk(s, v, a, a_max, j_lo, j_hi, dt, ds, cap, kappa, acc, jerk)
        s1, v1, a1 = _step(s, v, a, lo, dt)
        if v1 <= 0.0 or (a1 < 0.0 and v1 * 2.0 * _limits(s1, v1, a1, ds, cap, kappa, cdot, w2, acc, jerk)[3]
                         < a1 * a1):
            return a < 0.0 and a * a <= 2.0 * v * j_hi * (1.0 + 1e-9) and s - 2.0 * v * v / (3.0 * a) <= s_end + _END_TOL_M
        s, v, a = s1, v1, a1
    return False


@njit(cache=True)
def _admissible(s, v, a, j, s_end, dt, ds, cap, kappa, cdot, w2, acc, jerk):
    """Whether one step of j leaves a state from which the hardest stop is safe."""
    s1, v1, a1 = _step(s, v, a, j, dt)
    return v1 > 0.0 and _can_stop(s1, v1, a1, s_end, dt, ds, cap, kappa, cdot, w2, acc, jerk)


@njit(cache=True)
def _plan(s_end, dt, ds, cap, kappa, cdot, w2, acc, jerk, max_steps):
    t_out = np.zeros(max_steps + 2)
    s_out = np.zeros(max_steps + 2)
    v_out = np.zeros(max_steps + 2)
    a_out = np.zeros(max_steps + 2)
    t, s, v, a = 0.0, 0.0, 0.0, 0.0
    n = 1
    for _ in range(max_steps):
        _, a_max, j_lo, j_hi = _limits(s, v, a, ds, cap, kappa, cdot, w2, acc, jerk)
        # from j_stop, the first step of the simulated stop (safe whenever this state is), up to the most
        # jerk that keeps the acceleration within its bound
        j_stop = _stop_jerk(s, v, a, a_max, j_lo, j_hi, dt, ds, cap, kappa, acc, jerk)
        j_hi = max(_clamped(a, -a_max, a_max, j_lo, j_hi, dt)[1], j_stop)
        if _admissible(s, v, a, j_hi, s_end, dt, ds, cap, kappa, cdot, w2, acc, jerk):
            j = j_hi
        elif _admissible(s, v, a, j_stop, s_end, dt, ds, cap, kappa, cdot, w2, acc, jerk):
            lo, hi = j_stop, j_hi
            for _ in range(_BISECTIONS):
                mid = 0.5 * (lo + hi)
                if _admissible(s, v, a, mid, s_end, dt, ds, cap, kappa, cdot, w2, acc, jerk):
                    lo = mid
                else:
                    hi = mid
            j = lo
        elif a < 0.0 and v > 0.0:
            # the stop is due: the exact tail that reaches v = a = 0 together
            t += -2.0 * v / a
            s += -2.0 * v * v / (3.0 * a)
            t_out[n], s_out[n] = t, s
            return t_out[:n + 1], s_out[:n + 1], v_out[:n + 1], a_out[:n + 1], True
        else:
            return t_out[:n], s_out[:n], v_out[:n], a_out[:n], False  # (never expected) stranded
        s, v, a = _step(s, v, a, j, dt)
        t += dt
        t_out[n], s_out[n], v_out[n], a_out[n] = t, s, v, a
        n += 1
    return t_out[:n], s_out[:n], v_out[:n], a_out[:n], False


def plan_motion(length: float, tables: Tables, accel: float, jerk: float, dt: float = 0.02) -> Motion:
    """The motion from rest at s = 0 to rest at s = ``length`` (see the module docstring).

    The stop lands within micrometres of ``length``; the arc lengths (and speeds, accelerations) are then
    scaled by that tiny factor so that it lands exactly. RuntimeError if the law does not arrive.
    """
    if length <= 0.0:
        return Motion(*(np.zeros(1) for _ in range(4)))
    slowest = max(float(np.min(tables.cap)), 1e-3)
    max_steps = int(4.0 * length / slowest / dt) + 10000
    t, s, v, a, ok = _plan(float(length), float(dt), float(tables.ds), tables.cap, tables.kappa,
                           tables.cdot, tables.w2, float(accel), float(jerk), max_steps)
    if not ok or abs(s[-1] - length) > 1e-4 * length + 1e-5:
        raise RuntimeError(f"the time law did not arrive (stopped at {s[-1]:.4f} of {length:.4f} m)")
    k = length / s[-1]
    return Motion(t.copy(), s * k, v * k, a * k)
