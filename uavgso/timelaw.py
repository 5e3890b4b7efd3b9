"""A near time-optimal, jerk-limited motion along a curve, from rest to rest, within speed caps.

The vehicle moves along a curve C(s) (s its arc length; T = C', C'', C''' by arc length) with speed v = s',
tangential acceleration a = s'' and its derivative j = s'''. Its acceleration and jerk in space are

    acc  = a T + v^2 C''                                   |acc|^2 = a^2 + v^4 k^2        (k = |C''|)
    jerk = j T + 3 v a C'' + v^3 C'''                      |jerk|^2 = (j - v^3 k^2)^2 + |n|^2,
    n    = 3 v a C'' + v^3 (C''' + k^2 T),                 |n|^2 = 9 v^2 a^2 k^2 + 6 v^4 a (C''.C''') + v^6 w2

(w2 = |C''' + k^2 T|^2, as C'''.T = -k^2). The caller's tables give, per arc length, the speed cap (travel
speed, the climb and descent speeds along the tangent, v^2 k <= NORMAL_SHARE A and v^3 |C'''| <= JERK_SHARE
J); |a| is bounded by what v^2 k leaves of A and by 3 v |a| k <= ACCEL_JERK_SHARE J. A state within these
keeps |acc| <= A, and the jerk j = 0 keeps |jerk| <= (JERK_SHARE + ACCEL_JERK_SHARE) J <= J: the
tangential acceleration can always be held; the exact j interval at a state is [v^3 k^2 - R, v^3 k^2 + R],
R^2 = J^2 - |n|^2.

The law is greedy with a guarantee, in steps of ``dt`` with constant j: each step takes the largest j
(bisection) after which a stop, simulated with the same limits and the same steps, stays under the caps and
ends before the curve does. The simulated stop brakes with the lowest j down to braking no harder than the
bound on |a| anywhere a little ahead, and holds that; at the last step before it would be too late, it ends
with the exact stop (j = -J' down to a_m = -sqrt(J' v + a^2 / 2) or the bound on |a|, a hold there, then +J'
to v = a = 0 together). So the first step of a safe state's simulated stop is a safe step: the law never strands itself.
Accelerating as hard as possible as long as braking in time remains possible is the time-optimal policy of a
jerk-limited double integrator. The motion ends with that exact stop, once it lands at the end; should the
limits leave no way on but a stop (where a curve bends too sharply for its jerk), it stops there and goes on
from rest, and counts the stop. Deterministic.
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
_LOOKAHEAD = 8  # points ahead where a simulated stop looks for a tighter bound on |a|
_FINISH = 1e-5  # the motion ends with the exact stop once that lands this close (relative) to the end
_END_TOL_M = 1e-6
_MIN_PHASE_S = 1e-4  # a phase of the final stop shorter than this is no piece of its own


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
    """Knot times and the state (s, v, a) at each (constant j between knots), and the stops on the way."""

    t: FloatArray
    s: FloatArray
    v: FloatArray
    a: FloatArray
    stops: int  # where the limits left no way through but at rest (not expected on a curve from ``curve``)


@njit(cache=True, inline="always")
def _at(table, ds, s, pick_max):
    """Table value at s: the larger (or smaller) of the two grid neighbours, to stay on the safe side."""
    k = min(max(int(s / ds), 0), len(table) - 2)
    return max(table[k], table[k + 1]) if pick_max else min(table[k], table[k + 1])


@njit(cache=True, inline="always")
def _a_bound(s, v, ds, kappa, acc, jerk):
    """The bound on |a| at arc length s and speed v (looser at lower speed)."""
    k = _at(kappa, ds, s, True)
    bound = np.sqrt(max(acc * acc - (v * v * k) ** 2, 0.0))
    return min(bound, ACCEL_JERK_SHARE * jerk / (3.0 * v * k)) if v * k > 0.0 else bound


@njit(cache=True)
def _limits(s, v, a, ds, cap, kappa, cdot, w2, acc, jerk):
    """(cap, bound on |a|, lowest j, highest j) at state (s, v, a), exact at this state."""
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
def _too_late(v, a, jerk_b):
    """Whether even easing off at once, j = +jerk_b, reaches v = 0 while a < 0 (past the stop line)."""
    return a < 0.0 and 2.0 * jerk_b * v < a * a


@njit(cache=True)
def _stop_jerk(s, v, a, a_max, j_lo, j_hi, dt, ds, cap, kappa, acc, jerk):
    """The simulated stop's j: the lowest, down to braking no harder than the bound on |a| anywhere within
    the next 2 acc / jerk seconds at this speed (or the cap there, if lower: the stop will not be faster),
    so that it never runs into a tighter bound faster than the jerk limit lets it ease off; and keeping the
    next acceleration within the bound."""
    brake = a_max
    horizon = 2.0 * acc / jerk
    for i in range(1, _LOOKAHEAD + 1):
        tau = horizon * i / _LOOKAHEAD
        ahead = s + v * tau
        brake = min(brake, _a_bound(ahead, min(v, _at(cap, ds, ahead, False)), ds, kappa, acc, jerk))
    return min(max(j_lo, (-brake - a) / dt), j_hi, (a_max - a) / dt)


@njit(cache=True, inline="always")
def _exact_stop(v, a, jerk_b, a_max):
    """Phases of the exact stop from (v, a) (not too late): j = -jerk_b down to a_m = max(-sqrt(jerk_b v
    + a^2 / 2), -a_max), a hold at a_m (when clipped) and j = +jerk_b until v = a = 0 together. Returns
    (a_m, first phase, hold, last phase)."""
    a_m = -np.sqrt(jerk_b * v + 0.5 * a * a)
    hold = 0.0
    if a_m < -a_max:
        a_m = min(-a_max, a)
        hold = max((v + (a * a - 2.0 * a_m * a_m) / (2.0 * jerk_b)) / -a_m, 0.0)
    return a_m, (a - a_m) / jerk_b, hold, -a_m / jerk_b


@njit(cache=True, inline="always")
def _stop_state(s, v, a, jerk_b, a_m, t1, hold, tau):
    """(s, v, a) at time tau of the exact stop of ``_exact_stop``."""
    u = min(tau, t1)
    si, vi, ai = s + v * u + a * u * u / 2.0 - jerk_b * u ** 3 / 6.0, v + a * u - jerk_b * u * u / 2.0, a - jerk_b * u
    if tau > t1:
        u = min(tau - t1, hold)
        si, vi = si + vi * u + a_m * u * u / 2.0, vi + a_m * u
        ai = a_m
    if tau > t1 + hold:
        u = tau - t1 - hold
        si, vi, ai = si + vi * u + ai * u * u / 2.0 + jerk_b * u ** 3 / 6.0, vi + ai * u + jerk_b * u * u / 2.0, \
            ai + jerk_b * u
    return si, vi, ai


@njit(cache=True)
def _exact_stop_ok(s, v, a, s_end, jerk_b, a_max, ds, cap):
    """Whether the exact stop from (s, v, a) stays under the caps (at its speed peak and a few instants)
    and ends by s_end."""
    if _too_late(v, a, jerk_b):
        return False
    a_m, t1, hold, t2 = _exact_stop(v, a, jerk_b, a_max)
    duration = t1 + hold + t2
    for i in range(_LOOKAHEAD + 2):
        tau = max(a, 0.0) / jerk_b if i == _LOOKAHEAD + 1 else duration * i / _LOOKAHEAD
        si, vi, _ = _stop_state(s, v, a, jerk_b, a_m, t1, hold, tau)
        if vi > _at(cap, ds, si, False) * (1.0 + 1e-9) + 1e-12:
            return False
    return _stop_state(s, v, a, jerk_b, a_m, t1, hold, duration)[0] <= s_end + _END_TOL_M


@njit(cache=True)
def _can_stop(s, v, a, s_end, dt, ds, cap, kappa, cdot, w2, acc, jerk):
    """Whether the simulated stop from (s, v, a) stays within the limits and ends by s_end."""
    for _ in range(1_000_000):
        c, a_max, j_lo, j_hi = _limits(s, v, a, ds, cap, kappa, cdot, w2, acc, jerk)
        jerk_b = min(-j_lo, j_hi)
        if not _within(v, a, c, a_max) or s > s_end + _END_TOL_M or v <= 0.0 or jerk_b <= 0.0 \
                or _too_late(v, a, jerk_b):
            return False
        s1, v1, a1 = _step(s, v, a, _stop_jerk(s, v, a, a_max, j_lo, j_hi, dt, ds, cap, kappa, acc, jerk), dt)
        lo1, hi1 = _limits(s1, v1, a1, ds, cap, kappa, cdot, w2, acc, jerk)[2:]
        if v1 <= 0.0 or _too_late(v1, a1, min(-lo1, hi1)):
            return _exact_stop_ok(s, v, a, s_end, jerk_b, a_max, ds, cap)  # the last moment: stop exactly
        s, v, a = s1, v1, a1
    return False


@njit(cache=True)
def _admissible(s, v, a, j, s_end, dt, ds, cap, kappa, cdot, w2, acc, jerk):
    """Whether one step of j leaves a state from which the simulated stop is safe."""
    s1, v1, a1 = _step(s, v, a, j, dt)
    return v1 > 0.0 and _can_stop(s1, v1, a1, s_end, dt, ds, cap, kappa, cdot, w2, acc, jerk)


@njit(cache=True)
def _plan(s_end, dt, ds, cap, kappa, cdot, w2, acc, jerk, max_steps):
    """Knots (t, s, v, a) of the motion, the number of stops on the way, and whether it arrived."""
    t_out = np.zeros(max_steps + 2)
    s_out = np.zeros(max_steps + 2)
    v_out = np.zeros(max_steps + 2)
    a_out = np.zeros(max_steps + 2)
    t, s, v, a = 0.0, 0.0, 0.0, 0.0
    n, stops = 1, 0
    finish = max(_FINISH * s_end, _END_TOL_M)
    while n < max_steps:
        _, a_max, j_lo, j_hi = _limits(s, v, a, ds, cap, kappa, cdot, w2, acc, jerk)
        jerk_b = min(-j_lo, j_hi)
        stop = False
        if v > 0.0 and jerk_b > 0.0 and _exact_stop_ok(s, v, a, s_end, jerk_b, a_max, ds, cap):
            a_m, t1, hold, t2 = _exact_stop(v, a, jerk_b, a_max)
            stop = _stop_state(s, v, a, jerk_b, a_m, t1, hold, t1 + hold + t2)[0] >= s_end - finish
        if not stop:
            # from the simulated stop's first step (safe whenever this state is) up to the most jerk that
            # keeps the acceleration within its bound
            j_stop = _stop_jerk(s, v, a, a_max, j_lo, j_hi, dt, ds, cap, kappa, acc, jerk)
            j_hi = max(min(j_hi, (a_max - a) / dt), j_stop)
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
            elif v > 0.0 and jerk_b > 0.0 and _exact_stop_ok(s, v, a, s_end, jerk_b, a_max, ds, cap):
                stop = True  # the last moment: the exact stop (short of the end where the limits force one)
            else:
                return t_out[:n], s_out[:n], v_out[:n], a_out[:n], stops, False  # (never expected) stranded
        if not stop:
            s, v, a = _step(s, v, a, j, dt)
            t += dt
            t_out[n], s_out[n], v_out[n], a_out[n] = t, s, v, a
            n += 1
            continue
        # the exact stop, in steps of at most dt (the ends of its phases are knots, but for phases too
        # short to be pieces of their own)
        a_m, t1, hold, t2 = _exact_stop(v, a, jerk_b, a_max)
        duration = t1 + hold + t2
        taus = [0.0]
        begin = 0.0
        for length in (t1, hold, t2):
            if length > _MIN_PHASE_S:
                count = int(np.ceil(length / dt - 1e-9))
                for i in range(1, count + 1):
                    taus.append(begin + length * i / count)
            begin += length
        if duration - taus[-1] > _MIN_PHASE_S or len(taus) == 1:
            taus.append(duration)
        else:
            taus[-1] = duration
        if n + len(taus) > max_steps:
            break
        for tau in taus[1:]:
            t_out[n] = t + tau
            s_out[n], v_out[n], a_out[n] = _stop_state(s, v, a, jerk_b, a_m, t1, hold, tau)
            n += 1
        t, s, v, a = t_out[n - 1], s_out[n - 1], 0.0, 0.0
        v_out[n - 1], a_out[n - 1] = 0.0, 0.0
        if s >= s_end - finish:
            return t_out[:n], s_out[:n], v_out[:n], a_out[:n], stops, True
        stops += 1  # the limits forced a stop on the way: go on from rest
    return t_out[:n], s_out[:n], v_out[:n], a_out[:n], stops, False


def plan_motion(length: float, tables: Tables, accel: float, jerk: float, dt: float = 0.02) -> Motion:
    """The motion from rest at s = 0 to rest at s = ``length`` (see the module docstring).

    The stop lands within micrometres of ``length``; the arc lengths (and speeds, accelerations) are then
    scaled by that tiny factor so that it lands exactly. RuntimeError if the law does not arrive.
    """
    if length <= 0.0:
        return Motion(*(np.zeros(1) for _ in range(4)), 0)
    slowest = max(float(np.min(tables.cap)), 1e-3)
    max_steps = int(4.0 * length / slowest / dt) + 10000
    t, s, v, a, stops, ok = _plan(float(length), float(dt), float(tables.ds), tables.cap, tables.kappa,
                                  tables.cdot, tables.w2, float(accel), float(jerk), max_steps)
    if not ok or abs(s[-1] - length) > 1e-4 * length + 1e-5:
        raise RuntimeError(f"the time law did not arrive (stopped at {s[-1]:.4f} of {length:.4f} m)")
    k = length / s[-1]
    return Motion(t.copy(), s * k, v * k, a * k, int(stops))
