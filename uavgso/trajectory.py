"""Quintic trajectory through the waypoints (paper Section 3.4, eq. 11), timed to the vehicle's limits.

Each segment between two knots is a quintic fixed by position, velocity and acceleration at both ends,
so the curve is continuous in all three (C2). It is stored as one vector-valued scipy ``BPoly``: a quintic
in Bernstein form, whose six control points are

    c0 = p0,  c1 = p0 + v0 h/5,  c2 = p0 + 2 v0 h/5 + a0 h^2/20,
    c3 = p1 - 2 v1 h/5 + a1 h^2/20,  c4 = p1 - v1 h/5,  c5 = p1        (h = segment duration).

The ``smooth`` mode (``uavgso.smooth``: time-optimal, jerk-limited, through the waypoints without stopping)
builds the same ``Trajectory``; this module holds the two modes the paper's pipeline had. In both the speed and
acceleration along the whole curve stay within ``max_speed_m_s`` and ``max_accel_m_s2`` (certified from the
exact per-segment maxima, ``uavgso.certify``; jerk and vertical speeds are reported, not held); the nominal
speed (default: cruise) is the speed the profile aims for.

- ``"rest"`` (alias ``"paper"``, the paper's scheme): zero velocity and acceleration at every waypoint, so
  each segment is p0 + (p1 - p0) s(tau) with s = 10 tau^3 - 15 tau^4 + 6 tau^5: exactly on the polyline. Its duration is
  T = max(1.875 L / nominal, sqrt(5.7735 L / max_accel)): 1.875 L/T and 5.7735 L/T^2 are the exact peak
  speed and acceleration.
- ``"blend"`` (``plan_trajectory``'s default; missions fly ``smooth`` by default): every leg gets cut points
  ``ramp_m`` from its ends (the distance to reach the nominal speed), so the speed can ramp up, cruise and
  ramp down. At every interior knot the velocity points
  along the bisector of the two legs (along the leg at cut points), with speed at most ``(1 + cos turn)/2``
  of the nominal speed (full when straight, half at 90 degrees, zero on a reversal), limited by a
  forward-backward pass so that the along-leg v^2 changes by at most 2 a' d per segment (a' = max_accel/1.5,
  three quarters of that on a segment that bends, to leave room for turning the velocity). Knot
  accelerations are zero. A segment of length d is timed h = 2 d / (v0 + v1) (capped by the rest-to-rest
  time and by 5 d / (2 v)): a straight piece then speeds up monotonically from v0 to v1 with peak
  acceleration exactly 1.5 (v1^2 - v0^2) / (2 d), so straight pieces meet the limits by construction. Where
  a segment at a turn still exceeds them, the speed cap at the turn shrinks by its peak ratio and the
  profile is rebuilt; a final uniform time scaling (times x k, velocities / k: the same curve) certifies
  the maxima, found from the critical points of |v|^2 and |a|^2 on every segment.

Clearance is checked, never assumed: the curve is sampled at <= 2 cm of arc length, <= 1/200 s, and so
densely that it stays within 1 mm of the chords between samples (Bernstein derivative bounds), and every
consecutive sample pair is tested with ``World.segments_free``. Offending segments are repaired locally:

1. insert knots on the straight leg at a quarter of the offending segment from its turning end. They carry
   the leg's direction, so the curve between them is straight, and the bend shrinks toward the waypoint.
   On the last insertion round the distance is also kept below the waypoint's free room (distance to the
   nearest inflated obstacle or bounds face): the curve of a segment [A, q] lies within |q - A| of A (all
   six control points do), so that segment is then provably free;
2. bring the waypoint to rest (at once when it has no free room, e.g. it lies on a bounds face).

Why this always ends: with zero knot accelerations and 2 v h / 5 <= d at both ends (the timing ensures
it), a segment whose end velocities both point along it (or are zero) has all six control points on the
segment, so the curve lies on the (free) leg. Once every offending waypoint rests, all its segments are
straight: the worst case is the rest mode, which is free whenever the legs are. So PlanningError is raised only when the waypoint legs themselves are not free.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import BPoly

from .certify import (Maxima, dense_samples, derivative_control_points, hermite_control_points, maxima,
                      min_clearance, offending_segments, peak_norm)
from .errors import PlanningError
from .geometry import EPS, World
from .spec import TRAJECTORY_MODES, VehicleSpec

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

MODES = TRAJECTORY_MODES  # smooth, blend, rest, and paper: the same as rest, the paper's quintic
ALIASES = {"paper": "rest"}
REST_PEAK_SPEED = 1.875  # max of s'(tau) for s = 10 tau^3 - 15 tau^4 + 6 tau^5
REST_PEAK_ACCEL = 10.0 / math.sqrt(3.0)  # max |s''(tau)|, 5.7735
_SAME_POINT_M = 1e-9
_LIMIT_MARGIN = 1e-6  # relative slack kept below the limits after the exact check
_PROFILE_SLACK = 1e-3  # straight pieces stay this far below the acceleration limit
_MIN_SHRINK = 1.02  # smallest factor by which a violating turn's speed cap shrinks per round
_TURN_SHARE = 0.75  # share of the profile acceleration for speed changes on a segment that bends
_MIN_ROOM_M = 1e-6  # a turning waypoint with less free room around it is brought to rest, not blended


@dataclass(frozen=True)
class TrajectoryReport:
    """What the trajectory achieves, measured on the final curve (dense samples and exact maxima)."""

    mode: str
    duration_s: float
    max_speed_m_s: float  # maximum over the whole curve (critical points of |v|^2 per segment)
    max_accel_m_s2: float
    speed_limit_m_s: float
    accel_limit_m_s2: float
    min_clearance_m: float  # min over dense samples of the distance to the raw obstacles (see clearance_to)
    clearance_to: str  # "obstacles", or "bounds" when the world has no obstacles
    n_waypoints: int
    n_knots: int
    inserted_knots: int  # repair: knots added on legs (smooth: times a corner's rounding shrank)
    rest_waypoints: int  # repair: interior waypoints brought to rest (always 0 in "rest" mode)
    repair_rounds: int
    dense_samples: int
    max_sample_spacing_m: float  # bound on the arc length between consecutive checked samples
    max_chord_error_m: float  # bound on the curve's distance from the checked chords between samples
    samples_10hz: list[list[float]] = field(repr=False)  # [[t, x, y, z], ...] covering [0, duration]
    max_jerk_m_s3: float = 0.0  # exact maxima, like speed and acceleration
    max_climb_m_s: float = 0.0
    max_descent_m_s: float = 0.0
    jerk_limit_m_s3: float = math.inf
    climb_limit_m_s: float = math.inf
    descent_limit_m_s: float = math.inf
    length_m: float = 0.0  # of the flown curve (the chords of the dense samples)
    stops: int = 0  # interior points where the trajectory comes to rest (waypoints or not)

    @property
    def repairs(self) -> int:
        return self.inserted_knots + self.rest_waypoints

    @property
    def certified_limits(self) -> tuple[str, ...]:
        """The limits this mode is built to respect (every mode respects speed and acceleration)."""
        return ("speed", "accel", "jerk", "climb", "descent") if self.mode == "smooth" else ("speed", "accel")

    @property
    def within_limits(self) -> bool:
        """Whether the exact maxima respect every limit of ``certified_limits``."""
        pairs = {"speed": (self.max_speed_m_s, self.speed_limit_m_s),
                 "accel": (self.max_accel_m_s2, self.accel_limit_m_s2),
                 "jerk": (self.max_jerk_m_s3, self.jerk_limit_m_s3),
                 "climb": (self.max_climb_m_s, self.climb_limit_m_s),
                 "descent": (self.max_descent_m_s, self.descent_limit_m_s)}
        return all(pairs[name][0] <= pairs[name][1] for name in self.certified_limits)

    def to_json(self) -> dict[str, object]:
        """The CLI's ``trajectory`` object (its original keys; ``details_json`` adds the rest)."""
        return {"duration_s": self.duration_s, "max_speed_m_s": self.max_speed_m_s,
                "max_accel_m_s2": self.max_accel_m_s2, "min_clearance_m": self.min_clearance_m,
                "samples": self.samples_10hz}

    def details_json(self) -> dict[str, object]:
        """The keys added to the CLI's ``trajectory`` object: the mode, the jerk and vertical maxima, the
        limits and which of them the mode is certified against, the curve's length and its stops."""
        return {"mode": self.mode, "max_jerk_m_s3": self.max_jerk_m_s3, "max_climb_m_s": self.max_climb_m_s,
                "max_descent_m_s": self.max_descent_m_s, "length_m": self.length_m,
                "limits": {"speed_m_s": self.speed_limit_m_s, "accel_m_s2": self.accel_limit_m_s2,
                           "jerk_m_s3": self.jerk_limit_m_s3, "climb_m_s": self.climb_limit_m_s,
                           "descent_m_s": self.descent_limit_m_s},
                "certified_limits": list(self.certified_limits), "within_limits": self.within_limits,
                "stops": self.stops}


@dataclass(frozen=True, eq=False)
class Trajectory:
    """Piecewise quintic through ``knot_pos`` at ``knots_s`` with the given velocities and accelerations.

    ``waypoint_knots`` indexes the knots that are the input waypoints (repair may add knots between them).
    A trajectory that rounds its corners instead of passing them (the ``smooth`` mode) carries its input
    waypoints as ``route`` and the times it passes nearest to them as ``route_times_s``.
    Outside [0, duration] the vehicle holds the end point: positions clamp, derivatives are zero.
    """

    knots_s: FloatArray  # (N,)
    knot_pos: FloatArray  # (N, 3)
    knot_vel: FloatArray  # (N, 3)
    knot_acc: FloatArray  # (N, 3)
    waypoint_knots: IntArray  # (K,)
    mode: str
    report: TrajectoryReport | None = None
    _poly: BPoly | None = field(default=None, repr=False)
    route: FloatArray | None = None
    route_times_s: FloatArray | None = None

    @classmethod
    def from_knots(cls, knots_s: np.ndarray, pos: np.ndarray, vel: np.ndarray, acc: np.ndarray, *,
                   waypoint_knots: np.ndarray | None = None, mode: str = "custom") -> "Trajectory":
        """Build the C2 piecewise quintic from [pos, vel, acc] at strictly increasing knot times."""
        t = np.asarray(knots_s, float)
        pos, vel, acc = (np.asarray(a, float).reshape(len(t), 3) for a in (pos, vel, acc))
        wk = np.arange(len(t)) if waypoint_knots is None else np.asarray(waypoint_knots, np.int64)
        if len(t) == 1:
            return cls(t, pos, vel, acc, wk, mode)
        h = np.diff(t)
        if not np.all(h > 0):
            raise ValueError("knot times must be strictly increasing")
        return cls(t, pos, vel, acc, wk, mode, None, BPoly(hermite_control_points(pos, vel, acc, h), t))

    @property
    def duration_s(self) -> float:
        return float(self.knots_s[-1] - self.knots_s[0])

    @property
    def waypoint_times_s(self) -> FloatArray:
        return self.knots_s[self.waypoint_knots] if self.route_times_s is None else self.route_times_s

    @property
    def waypoints(self) -> FloatArray:
        return self.knot_pos[self.waypoint_knots] if self.route is None else self.route

    def evaluate(self, t: np.ndarray | float, derivative: int = 0) -> FloatArray:
        """Position (0), velocity (1), acceleration (2), ... at times ``t``: an (m, 3) array."""
        if derivative < 0:
            raise ValueError("derivative must be >= 0")
        tt = np.atleast_1d(np.asarray(t, float)).ravel()
        t0, t1 = self.knots_s[0], self.knots_s[-1]
        if self._poly is None:
            out = np.zeros((len(tt), 3))
            if derivative == 0:
                out[:] = self.knot_pos[0]
            return out
        if derivative > 5:
            return np.zeros((len(tt), 3))
        poly = self._poly if derivative == 0 else self._poly.derivative(derivative)
        out = poly(np.clip(tt, t0, t1))
        if derivative > 0:
            out[(tt < t0) | (tt > t1)] = 0.0
        return out

    def sample(self, rate_hz: float) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Times (m,) at ``rate_hz`` from 0, always including the final instant, and pos/vel/acc (m, 3)."""
        t = sample_times(self.duration_s, rate_hz) + self.knots_s[0]
        return t, self.evaluate(t, 0), self.evaluate(t, 1), self.evaluate(t, 2)


def sample_times(duration_s: float, rate_hz: float) -> FloatArray:
    """0, 1/rate, 2/rate, ... and ``duration_s`` itself (the last interval may be shorter)."""
    if not rate_hz > 0:
        raise ValueError("rate_hz must be positive")
    n = int(math.floor(duration_s * rate_hz + 1e-9))
    t = np.arange(n + 1) / rate_hz
    if duration_s - t[-1] > 1e-9:
        t = np.append(t, duration_s)
    return t


@dataclass(frozen=True)
class _Limits:
    nominal: float  # cruise speed of the profile; the rest mode's peak speed
    speed: float
    accel: float

    @property
    def profile_accel(self) -> float:
        """Acceleration of the speed profile: a straight quintic piece timed h = 2 d / (v0 + v1) peaks at
        exactly 1.5 (v1^2 - v0^2) / (2 d), so profiles built with accel / 1.5 respect the limit there
        (with a little slack, so that the turns, not the straight pieces, decide what must slow down)."""
        return self.accel * (1.0 - _PROFILE_SLACK) / 1.5


def _rest_times(length: FloatArray, lim: _Limits) -> FloatArray:
    """Rest-to-rest durations: peak speed 1.875 L/T <= nominal, peak acceleration 5.7735 L/T^2 <= limit."""
    return np.maximum(REST_PEAK_SPEED * length / lim.nominal, np.sqrt(REST_PEAK_ACCEL * length / lim.accel))


def _knot_directions(pos: FloatArray, rest: NDArray[np.bool_]) -> tuple[FloatArray, FloatArray]:
    """Unit velocity direction per knot (the legs' bisector; zero at rest) and cos(turn / 2) there."""
    direction = np.zeros_like(pos)
    cos_half = np.zeros(len(pos))
    if len(pos) < 3:
        return direction, cos_half
    u = np.diff(pos, axis=0)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    bis = u[:-1] + u[1:]
    nb = np.linalg.norm(bis, axis=1)  # = 2 cos(turn / 2)
    ok = nb > 1e-9
    direction[1:-1][ok] = bis[ok] / nb[ok, None]
    cos_half[1:-1] = 0.5 * nb
    direction[rest] = 0.0
    cos_half[rest] = 0.0
    return direction, cos_half


def _speed_profile(length: FloatArray, cap: FloatArray, along: FloatArray, accel: FloatArray) -> FloatArray:
    """Knot speeds <= cap whose components along the legs change by at most 2 accel[j] d in v^2 on
    segment j (a forward and a backward pass)."""
    speed = np.where(along > 0, cap, 0.0)
    budget = 2.0 * accel * length
    for i in range(1, len(speed)):
        if along[i] > 0:
            reach = math.sqrt((speed[i - 1] * along[i - 1]) ** 2 + budget[i - 1])
            speed[i] = min(speed[i], reach / along[i])
    for i in range(len(speed) - 2, -1, -1):
        if along[i] > 0:
            reach = math.sqrt((speed[i + 1] * along[i + 1]) ** 2 + budget[i])
            speed[i] = min(speed[i], reach / along[i])
    return speed


def _segment_times(length: FloatArray, speed: FloatArray, along: FloatArray, lim: _Limits) -> FloatArray:
    """h = 2 d / (v0 + v1) from the along-leg speeds, never longer than rest-to-rest, and short enough
    that 2 v h / 5 <= d at both ends: then every control point lies within d of each end knot."""
    with np.errstate(divide="ignore"):
        mean = 2.0 * length / (speed[:-1] * along[:-1] + speed[1:] * along[1:])
        hull = 2.5 * length / np.maximum(speed[:-1], speed[1:])
    return np.minimum.reduce([mean, hull, _rest_times(length, lim)])


def _time_knots(pos: FloatArray, rest: NDArray[np.bool_], lim: _Limits,
                iterations: int = 40) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Segment durations h, knot velocities and control points within the limits.

    Speed caps at the knots -> speed profile -> segment times -> peaks per segment. Straight pieces come
    out within the limits by construction; where a segment still exceeds them, the caps at its turning
    ends shrink by its peak ratio (at least _MIN_SHRINK) and the profile is rebuilt. A final uniform
    time scaling (times x k, velocities / k: the same curve) certifies the maxima.
    """
    length = np.linalg.norm(np.diff(pos, axis=0), axis=1)
    direction, along = _knot_directions(pos, rest)
    cap = lim.nominal * along**2  # (1 + cos turn) / 2 of the nominal speed
    turning = (along > 0) & (along < 1.0 - 1e-9)
    # a segment that bends keeps part of the acceleration for turning the velocity
    accel = np.where(turning[:-1] | turning[1:], _TURN_SHARE, 1.0) * lim.profile_accel
    zero = np.zeros_like(pos)
    for _ in range(iterations):
        speed = _speed_profile(length, cap, along, accel)
        h = _segment_times(length, speed, along, lim)
        vel = speed[:, None] * direction
        ctrl = hermite_control_points(pos, vel, zero, h)
        dv, da, _ = derivative_control_points(ctrl, h)
        v_peak, a_peak = peak_norm(dv), peak_norm(da)
        ratio = np.maximum(v_peak / lim.speed, np.sqrt(a_peak / lim.accel)) / (1.0 - _LIMIT_MARGIN)
        over = np.flatnonzero(ratio > 1.0)
        if len(over) == 0 or not np.any(speed[over] + speed[over + 1] > 0):
            break  # within the limits, or only rest-to-rest segments left (the final scaling fixes those)
        # Slow down at the turns (a straight piece exceeds the limits only through them), by at least
        # a few percent per round: near the limit the peak falls more slowly than the turn speed.
        ends = np.concatenate([over, over + 1])
        shrink = np.tile(np.maximum(ratio[over], _MIN_SHRINK), 2)
        if np.any(turning[ends]):
            ends, shrink = ends[turning[ends]], shrink[turning[ends]]
        np.minimum.at(cap, ends, speed[ends] / shrink)
    scale = float(np.max(ratio))
    if scale > 1.0:
        h = h * scale
        vel = vel / scale
        ctrl = hermite_control_points(pos, vel, zero, h)
    return h, vel, ctrl


def _split_legs(pos: FloatArray, ramp_m: float) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Cut points ``ramp_m`` from both ends of each leg (one at its middle when shorter than 2 ramp_m),
    so the speed profile can ramp up, cruise and ramp down; also the flags of the original points."""
    a, b = pos[:-1], pos[1:]
    frac = np.minimum(ramp_m / np.linalg.norm(b - a, axis=1), 0.5)[:, None]
    rows = np.stack([a, a + frac * (b - a), b - frac * (b - a)], axis=1)  # (legs, 3, 3)
    keep = np.ones(rows.shape[:2], dtype=bool)
    keep[:, 2] = frac[:, 0] < 0.5 - 1e-9
    original = np.zeros(rows.shape[:2], dtype=bool)
    original[:, 0] = True
    return np.vstack([rows[keep], pos[-1:]]), np.append(original[keep], True)


def _curving(vel: FloatArray, direction: FloatArray) -> NDArray[np.bool_]:
    """Whether each knot velocity leaves the segment's line (then the segment may curve)."""
    along = np.einsum("ij,ij->i", vel, direction)
    off = np.linalg.norm(vel - along[:, None] * direction, axis=1)
    return (off > 1e-9 * (1.0 + np.linalg.norm(vel, axis=1))) | (along < 0.0)


def _room(world: World, pos: FloatArray) -> FloatArray:
    """Distance from each point to the nearest inflated obstacle or bounds face, less the test's EPS."""
    room = np.min(np.minimum(pos - world.bounds_lo, world.bounds_hi - pos), axis=1)
    for solid in world.inflated:
        room = np.minimum(room, solid.distance(pos))
    return room - 2 * EPS


def plan_trajectory(waypoints: np.ndarray, world: World, vehicle: VehicleSpec, *, mode: str = "blend",
                    speed_m_s: float | None = None, repair: bool = True, insert_rounds: int = 3,
                    insert_fraction: float = 0.25, ramp_m: float | None = None,
                    sample_spacing_m: float = 0.02, sample_rate_hz: float = 200.0,
                    **smooth_resolution: float) -> Trajectory:
    """A collision-checked quintic trajectory through ``waypoints`` (K, 3), with its report attached.

    ``speed_m_s`` (default: the vehicle's cruise speed) is the nominal speed: the rest mode's peak speed and
    the blend mode's cruise speed; the hard limits, certified on the final curve, are ``max_speed_m_s`` and
    ``max_accel_m_s2``. In blend mode each leg is cut ``ramp_m`` from both ends (default: the distance to
    reach the nominal speed from rest), so that the speed profile can ramp up, cruise and ramp down.
    ``repair=False`` raises instead of repairing, to expose the raw curve's collisions.
    ``mode="smooth"`` builds the time-optimal, jerk-limited, non-stop trajectory of ``uavgso.smooth``
    instead (``insert_*`` and ``ramp_m`` do not apply to it, ``smooth_resolution`` (``table_step_m``, ``dt_s``)
    only to it); ``"paper"`` is ``"rest"``.
    Raise PlanningError when a waypoint leg is not collision-free, or (never expected) repair fails.
    """
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
    mode = ALIASES.get(mode, mode)
    wp = np.asarray(waypoints, float)
    if wp.ndim != 2 or wp.shape[1] != 3 or len(wp) == 0 or not np.all(np.isfinite(wp)):
        raise ValueError(f"waypoints must be a non-empty finite (K, 3) array, got shape {wp.shape}")
    nominal = vehicle.cruise_speed_m_s if speed_m_s is None else float(speed_m_s)
    if not 0.0 < nominal <= vehicle.max_speed_m_s:
        raise ValueError(f"speed_m_s must be in (0, max_speed_m_s={vehicle.max_speed_m_s}], got {nominal}")
    if not 0.0 < insert_fraction < 0.5:
        raise ValueError("insert_fraction must be in (0, 0.5)")
    lim = _Limits(nominal, vehicle.max_speed_m_s, vehicle.max_accel_m_s2)

    keep = np.ones(len(wp), dtype=bool)
    keep[1:] = np.linalg.norm(np.diff(wp, axis=0), axis=1) > _SAME_POINT_M
    wp = wp[keep]
    if len(wp) == 1:
        return _stationary(wp, world, mode, lim, vehicle)
    legs_free = world.segments_free(wp[:-1], wp[1:])
    if not np.all(legs_free):
        k = int(np.flatnonzero(~legs_free)[0])
        raise PlanningError(f"waypoint leg {wp[k].tolist()} -> {wp[k + 1].tolist()} is not collision-free")
    if mode == "smooth":
        from .smooth import plan_smooth

        return plan_smooth(wp, world, vehicle, speed_m_s=nominal, repair=repair, sample_spacing_m=sample_spacing_m,
                           sample_rate_hz=sample_rate_hz, **smooth_resolution)

    knots = _Knots.for_mode(wp, world, mode, lim, ramp_m)
    inserted = rested = rounds = 0
    while True:
        h, vel, ctrl = _time_knots(knots.pos, knots.rest, lim)
        dense = dense_samples(ctrl, h, sample_spacing_m, sample_rate_hz)
        bad = offending_segments(dense, world, len(h))
        if len(bad) == 0:
            break
        if not repair:
            raise PlanningError(f"{mode} trajectory collides on {len(bad)} segment(s) and repair is off")
        rounds += 1
        if rounds > insert_rounds + len(knots.pos):
            raise PlanningError("trajectory repair did not converge")
        added, stopped = knots.repair(bad, vel, insert_fraction if rounds <= insert_rounds else None,
                                      within_room=rounds == insert_rounds)
        inserted, rested = inserted + added, rested + stopped

    t = np.concatenate([[0.0], np.cumsum(h)])
    traj = Trajectory.from_knots(t, knots.pos, vel, np.zeros_like(vel),
                                 waypoint_knots=np.flatnonzero(knots.is_wp), mode=mode)
    peaks = maxima(ctrl, h)
    clearance, clearance_to = min_clearance(world, dense.pos)
    report = TrajectoryReport(
        mode=mode, duration_s=traj.duration_s, max_speed_m_s=peaks.speed, max_accel_m_s2=peaks.accel,
        speed_limit_m_s=lim.speed, accel_limit_m_s2=lim.accel, min_clearance_m=clearance,
        clearance_to=clearance_to, n_waypoints=len(wp), n_knots=len(knots.pos), inserted_knots=inserted,
        rest_waypoints=rested, repair_rounds=rounds, dense_samples=len(dense.pos),
        max_sample_spacing_m=dense.spacing_m, max_chord_error_m=dense.chord_error_m,
        samples_10hz=samples_json(traj, 10.0), **limit_fields(peaks, vehicle),
        length_m=float(np.sum(np.linalg.norm(np.diff(dense.pos, axis=0), axis=1))),
        stops=len(wp) - 2 if mode == "rest" else rested)
    return replace(traj, report=report)


@dataclass
class _Knots:
    """The curve's shape, changed by repair: knot positions and, per knot, whether it is an input
    waypoint, whether it rests, and its free room (distance to the nearest inflated obstacle or bounds
    face; waypoints only, the other knots never turn)."""

    pos: FloatArray
    is_wp: NDArray[np.bool_]
    rest: NDArray[np.bool_]
    room: FloatArray

    @classmethod
    def for_mode(cls, wp: FloatArray, world: World, mode: str, lim: _Limits, ramp_m: float | None) -> "_Knots":
        if mode == "rest":
            pos, is_wp = wp.copy(), np.ones(len(wp), dtype=bool)
            rest = np.ones(len(pos), dtype=bool)
        else:
            ramp = ramp_m if ramp_m is not None else lim.nominal**2 / (2.0 * lim.profile_accel)
            pos, is_wp = _split_legs(wp, ramp)
            rest = np.zeros(len(pos), dtype=bool)
            rest[[0, -1]] = True
        return cls(pos, is_wp, rest, np.where(is_wp, _room(world, pos), 0.0))

    def repair(self, bad: IntArray, vel: FloatArray, fraction: float | None,
               within_room: bool) -> tuple[int, int]:
        """One repair round on the offending segments ``bad``: insert a knot ``fraction`` of the segment
        from each turning end (also within the waypoint's room when ``within_room``), or, with
        ``fraction=None`` or no room, bring the turning ends to rest. Return (knots added, knots stopped)."""
        step = self.pos[bad + 1] - self.pos[bad]
        length = np.linalg.norm(step, axis=1)
        u = step / length[:, None]
        at_start, at_end = _curving(vel[bad], u), _curving(vel[bad + 1], u)
        seg = np.concatenate([bad[at_start], bad[at_end]])
        knot = np.concatenate([bad[at_start], bad[at_end] + 1])
        sign = np.concatenate([np.ones(at_start.sum()), -np.ones(at_end.sum())])  # into the segment
        if len(seg) == 0:
            raise PlanningError("trajectory collides on a straight segment: the waypoint legs are not free "
                                "by the dense check (numerically at the obstacle surface)")
        stop = np.ones(len(knot), dtype=bool) if fraction is None else self.room[knot] <= _MIN_ROOM_M
        to_rest = np.unique(knot[stop])
        stopped = int(np.count_nonzero(~self.rest[to_rest]))
        self.rest[to_rest] = True
        grow = ~self.rest[knot]
        if fraction is None or not np.any(grow):
            return 0, stopped
        seg, knot, sign = seg[grow], knot[grow], sign[grow]
        k = np.searchsorted(bad, seg)
        dist = fraction * length[k]
        if within_room:
            # The curve of a segment [A, q] lies in the ball of radius |q - A| around A (see the module
            # docstring): inside A's free room this insertion makes that segment provably free.
            dist = np.minimum(dist, 0.9 * self.room[knot])
        new_pts = self.pos[knot] + (sign * dist)[:, None] * u[k]
        order = np.lexsort((-sign, seg))  # by segment; the point nearer the segment's start first
        where = seg[order] + 1
        self.pos = np.insert(self.pos, where, new_pts[order], axis=0)
        self.is_wp = np.insert(self.is_wp, where, False)
        self.rest = np.insert(self.rest, where, False)
        self.room = np.insert(self.room, where, 0.0)
        return len(new_pts), stopped


def limit_fields(peaks: Maxima, vehicle: VehicleSpec) -> dict[str, float]:
    """The report's jerk and vertical maxima, and the vehicle's limits on them."""
    return {"max_jerk_m_s3": peaks.jerk, "max_climb_m_s": peaks.climb, "max_descent_m_s": peaks.descent,
            "jerk_limit_m_s3": vehicle.max_jerk_m_s3, "climb_limit_m_s": vehicle.max_climb_m_s,
            "descent_limit_m_s": vehicle.max_descent_m_s}


def samples_json(traj: Trajectory, rate_hz: float) -> list[list[float]]:
    t, p, _, _ = traj.sample(rate_hz)
    return np.column_stack([t, p]).tolist()


def _stationary(wp: FloatArray, world: World, mode: str, lim: _Limits, vehicle: VehicleSpec) -> Trajectory:
    """A single waypoint: a zero-length trajectory that holds it."""
    if not world.points_free(wp)[0]:
        raise PlanningError(f"waypoint {wp[0].tolist()} is inside an obstacle or out of bounds")
    zero = np.zeros((1, 3))
    traj = Trajectory.from_knots(np.zeros(1), wp, zero, zero, mode=mode)
    clearance, clearance_to = min_clearance(world, wp)
    report = TrajectoryReport(mode, 0.0, 0.0, 0.0, lim.speed, lim.accel, clearance, clearance_to, 1, 1,
                              0, 0, 0, 1, 0.0, 0.0, samples_json(traj, 10.0),
                              **limit_fields(Maxima(0.0, 0.0, 0.0, 0.0, 0.0), vehicle))
    return replace(traj, report=report)
