"""The ``smooth`` trajectory: time-optimal and jerk-limited, through the flight path without stopping.

1. **Curve** (``uavgso.curve``): a quintic B-spline that runs along the flight path's legs and rounds each
   corner inside it, as wide as a corner's reach allows (initially the distance to take a turn at travel
   speed, ``cruise^2 / max_accel``).
2. **Clearance**: the curve is sampled every centimetre and every chord is tested exactly; where it touches an
   inflated obstacle, the reach of the nearest corner shrinks by a quarter, and a corner that cannot be
   rounded even within 2 cm is flown at rest (the curve is split there). A corner whose rounding
   comes within a centimetre of an obstacle shrinks too, down to a reach of 5 cm, so that setpoints in
   float32 or another frame are still free.
3. **Time law** (``uavgso.timelaw``): the jerk-limited, greedy-with-guaranteed-braking motion along the curve
   from rest to rest, within the travel speed (``cruise_speed_m_s``), the climb and descent speeds, the
   acceleration and the jerk (norms of the 3-D vectors).
4. **Trajectory**: knots every time-law step (20 ms) with exact position, velocity and acceleration of the
   curve motion, joined by the quintics of ``Trajectory.from_knots`` (C2: position, velocity and acceleration
   continuous).
5. **Certification** (``uavgso.certify``): the exact maxima of speed, acceleration, jerk, climb and descent of
   those quintics; if any exceeds its limit (the time law works on tables, a little below the limits), all
   times stretch by the one factor that brings the worst back to its limit (the same curve, speed / k,
   acceleration / k^2, jerk / k^3); a jerk excess up to 30 % first has the time law run again with its jerk
   target lowered by the excess, which slows only where the jerk binds. Then dense samples (<= 2 cm, <= 5 ms,
   within 1 mm of their chords) and the exact segment test on every chord; a hit sends the nearest corner
   back to step 2.
6. **Crawling corners**: where a corner left room for so tight a rounding only that the vehicle crawls round
   it, the trajectory with those corners at rest is made too, and the faster one kept.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from .certify import Maxima, dense_samples, hermite_control_points, maxima, min_clearance, offending_segments
from .collide import Obstacles
from .curve import Curve, control_polygon
from .errors import PlanningError
from .geometry import World
from .spec import VehicleSpec
from .timelaw import JERK_SHARE, NORMAL_SHARE, Motion, Tables, plan_motion
from .trajectory import Trajectory, TrajectoryReport, limit_fields, samples_json

FloatArray = NDArray[np.float64]

_MARGIN = 0.995  # the time law aims this far below each limit
_JERK_MARGIN = 0.97  # and this far below the jerk limit (it holds the jerk per step, the curve turns within it)
_TABLE_STEP_M = 0.01  # arc length between the time law's table samples (and the curve's clearance samples)
_MIN_REACH_M = 0.02  # a corner that cannot be rounded within this reach is flown at rest
_RETIME_UP_TO = 1.3  # the time law runs again for a jerk excess up to this factor
_MAX_ROUNDS = 60
_SHRINK = 0.75  # a corner whose rounding touches an obstacle rounds within this share of its reach next
_ROOM_M = 0.01  # and so does one whose rounding comes closer than this, down to a reach of _ROOMY_REACH_M,
_ROOMY_REACH_M = 0.05  # so that what the vehicle is sent (float32 setpoints, other frames) is still free
_DT_S = 0.02
_REST_BELOW = 0.3  # a corner rounded slower than this share of the travel speed is tried at rest


@dataclass
class _Piece:
    """One curve between two points at rest, sampled on its arc-length grid."""

    curve: Curve
    s: FloatArray
    pos: FloatArray
    tangent: FloatArray
    c2: FloatArray
    c3: FloatArray

    @classmethod
    def build(cls, points: FloatArray, reach: FloatArray) -> "_Piece":
        curve = Curve.from_polygon(control_polygon(points, reach))
        n = max(int(math.ceil(curve.length / _TABLE_STEP_M)), 50) + 1
        s = np.linspace(0.0, curve.length, n)
        pos, tangent, c2, c3 = curve.frames(curve.param_at(s))
        return cls(curve, s, pos, tangent, c2, c3)

    def tables(self, cruise: float, vehicle: VehicleSpec) -> Tables:
        """The time law's limits along the curve (see ``uavgso.timelaw``), each a little below the vehicle's."""
        accel, jerk = _MARGIN * vehicle.max_accel_m_s2, _JERK_MARGIN * vehicle.max_jerk_m_s3
        kappa = np.linalg.norm(self.c2, axis=1)
        w2 = np.sum((self.c3 + kappa[:, None] ** 2 * self.tangent) ** 2, axis=1)
        tz = self.tangent[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            cap = np.minimum.reduce([
                np.full(len(tz), cruise),
                np.where(tz > 0, _MARGIN * vehicle.max_climb_m_s / tz, np.inf),
                np.where(tz < 0, _MARGIN * vehicle.max_descent_m_s / -tz, np.inf),
                np.sqrt(NORMAL_SHARE * accel / kappa),
                np.cbrt(JERK_SHARE * jerk / np.linalg.norm(self.c3, axis=1))])
        return Tables(float(self.s[1] - self.s[0]), cap, kappa, np.einsum("ij,ij->i", self.c2, self.c3), w2)

    def states(self, motion: Motion) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Position, velocity and acceleration of the motion along the curve at its knots."""
        pos, tangent, c2, _ = self.curve.frames(self.curve.param_at(motion.s))
        vel = motion.v[:, None] * tangent
        acc = motion.a[:, None] * tangent + (motion.v**2)[:, None] * c2
        return pos, vel, acc


def _nearest_corner(points: FloatArray, corners: NDArray[np.int64], wp: FloatArray) -> NDArray[np.int64]:
    """The corner (index into wp) nearest to each point."""
    d = np.linalg.norm(points[:, None, :] - wp[corners][None, :, :], axis=2)
    return corners[np.argmin(d, axis=1)]


def plan_smooth(wp: FloatArray, world: World, vehicle: VehicleSpec, *, speed_m_s: float, repair: bool = True,
                sample_spacing_m: float = 0.02, sample_rate_hz: float = 200.0) -> Trajectory:
    """The smooth trajectory through the waypoints ``wp`` (K >= 2, distinct, legs free); see the module
    docstring. ``speed_m_s`` is the travel speed. PlanningError if repair is off and the curve collides.

    A corner that leaves room for so tight a rounding only that the vehicle crawls round it (below
    _REST_BELOW of the travel speed) is tried at rest too: stopping there and turning on the spot can be
    faster, and the faster of the two is kept."""
    # no motion along the path from rest to rest gets faster than sqrt(max_accel * length): a higher travel
    # speed would only widen the corners' reach beyond the path (and overflow for absurd speeds)
    length = float(np.sum(np.linalg.norm(np.diff(wp, axis=0), axis=1)))
    cruise = min(float(speed_m_s), vehicle.max_speed_m_s, math.sqrt(vehicle.max_accel_m_s2 * length)) * _MARGIN
    fit = _Fitting(wp, world, vehicle, cruise, repair, sample_spacing_m, sample_rate_hz)
    rest = np.zeros(len(wp), dtype=bool)
    rest[[0, -1]] = True
    traj, reach, rest = fit(np.full(len(wp), cruise**2 / vehicle.max_accel_m_s2), rest)
    crawl = fit.crawling(traj, reach, rest)
    if len(crawl):
        stop = rest.copy()
        stop[crawl] = True
        stopped = fit(reach, stop)[0]
        if stopped.duration_s < traj.duration_s:
            traj = stopped
    return traj


class _Fitting:
    """The repair loop of the module docstring's steps 2-5, for given reaches and corners at rest."""

    def __init__(self, wp: FloatArray, world: World, vehicle: VehicleSpec, cruise: float, repair: bool,
                 spacing_m: float, rate_hz: float) -> None:
        self.wp, self.world, self.vehicle, self.cruise, self.repair = wp, world, vehicle, cruise, repair
        self.spacing_m, self.rate_hz = spacing_m, rate_hz
        self.obstacles = Obstacles.from_world(world)
        self.roomy = Obstacles.from_world(replace(world, inflated=tuple(o.inflated(_ROOM_M) for o in world.inflated)))

    def __call__(self, reach: FloatArray, rest: NDArray[np.bool_]) -> tuple[Trajectory, FloatArray, NDArray[np.bool_]]:
        """The certified trajectory, and the reaches and rests it ended with."""
        wp, reach, rest = self.wp, reach.copy(), rest.copy()
        shrinks = 0
        for rounds in range(_MAX_ROUNDS):
            stops = np.flatnonzero(rest)
            pieces = [(int(a), int(b), _Piece.build(wp[a:b + 1], reach[a:b + 1]))
                      for a, b in zip(stops[:-1], stops[1:])]
            hit: set[int] = set()
            for a, b, piece in pieces:
                if b == a + 1:
                    continue  # a straight leg, free
                bad = ~self.obstacles.segments_free(piece.pos[:-1], piece.pos[1:])
                hit |= set(_nearest_corner(piece.pos[1:][bad], np.arange(a + 1, b), wp).tolist())
                close = ~self.roomy.segments_free(piece.pos[:-1], piece.pos[1:]) & ~bad
                near = _nearest_corner(piece.pos[1:][close], np.arange(a + 1, b), wp)
                hit |= {int(i) for i in near if reach[i] * _SHRINK >= _ROOMY_REACH_M}
            if not hit:
                traj, bad_points = _timed(wp, pieces, self.world, self.obstacles, self.vehicle, self.cruise,
                                          self.spacing_m, self.rate_hz)
                if not len(bad_points):
                    break
                corners = np.flatnonzero(~rest)
                if not len(corners):
                    raise PlanningError("smooth trajectory collides on straight legs (numerically at an obstacle)")
                hit = set(_nearest_corner(bad_points, corners, wp).tolist())
            if not self.repair:
                raise PlanningError(f"smooth trajectory collides near {len(hit)} corner(s) and repair is off")
            for i in hit:
                reach[i] *= _SHRINK
                shrinks += 1
                rest[i] |= reach[i] < _MIN_REACH_M
        else:
            raise PlanningError("smooth trajectory repair did not converge")
        rested = int(np.sum(rest[1:-1]))
        report = replace(traj.report, inserted_knots=shrinks, rest_waypoints=rested, repair_rounds=rounds,
                         stops=traj.report.stops + rested)
        return replace(traj, report=report), reach, rest

    def crawling(self, traj: Trajectory, reach: FloatArray, rest: NDArray[np.bool_]) -> NDArray[np.int64]:
        """The rounded corners the vehicle passes slower than _REST_BELOW of the travel speed."""
        corners = np.flatnonzero(~rest)
        if not len(corners):
            return corners
        near = np.linalg.norm(traj.knot_pos[:, None, :] - self.wp[corners][None, :, :], axis=2) \
            <= np.maximum(3.0 * reach[corners], 0.1)
        speed = np.linalg.norm(traj.knot_vel, axis=1)[:, None]
        slowest = np.min(np.where(near, speed, np.inf), axis=0)
        return corners[slowest < _REST_BELOW * self.cruise]


def _knots(wp: FloatArray, pieces: list, vehicle: VehicleSpec, cruise: float,
           jerk: float) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, int]:
    """Knot times, positions, velocities, accelerations of the motion along the pieces, one after the
    other, the times it passes nearest to each waypoint, and the stops the time law made on the way."""
    times, pos, vel, acc, route_times = [], [], [], [], np.zeros(len(wp))
    offset, stops = 0.0, 0
    for a, b, piece in pieces:
        try:
            motion = plan_motion(piece.curve.length, piece.tables(cruise, vehicle), _MARGIN * vehicle.max_accel_m_s2,
                                 jerk, _DT_S)
        except RuntimeError as exc:  # never seen since the law restarts from rest where it must stop
            raise PlanningError(f"smooth trajectory: {exc}") from None
        p, v, ac = piece.states(motion)
        first = 0 if not times else 1  # the piece starts where the last one rested
        times.append(motion.t[first:] + offset)
        pos.append(p[first:])
        vel.append(v[first:])
        acc.append(ac[first:])
        nearest = np.argmin(np.linalg.norm(piece.pos[None, :, :] - wp[a:b + 1, None, :], axis=2), axis=1)
        route_times[a:b + 1] = offset + np.interp(piece.s[nearest], motion.s, motion.t)
        offset += float(motion.t[-1])
        stops += motion.stops
    t, p, v, ac = (np.concatenate(x) for x in (times, pos, vel, acc))
    return t, p, v, ac, route_times, stops


def _timed(wp: FloatArray, pieces: list, world: World, obstacles: Obstacles, vehicle: VehicleSpec, cruise: float,
           spacing_m: float, rate_hz: float) -> tuple[Trajectory, FloatArray]:
    """The certified trajectory along the pieces, and the dense sample points where it collides.

    The time law holds the jerk per step while the curve turns within it, so the exact jerk can exceed
    its target where the curvature changes fast: for an excess up to _RETIME_UP_TO the law runs again
    (twice at most) with the target lowered by the excess, which slows only where the jerk binds; what
    excess remains, and any of the other limits, is removed by stretching all times by one factor."""
    jerk = _JERK_MARGIN * vehicle.max_jerk_m_s3
    for _ in range(3):
        t, p, v, ac, route_times, stops = _knots(wp, pieces, vehicle, cruise, jerk)
        h = np.diff(t)
        peaks = maxima(hermite_control_points(p, v, ac, h), h)
        if not vehicle.max_jerk_m_s3 < peaks.jerk <= _RETIME_UP_TO * vehicle.max_jerk_m_s3:
            break  # within the limit, or far off it (a corner too tight: the stretch below is cheaper)
        jerk *= 0.999 * vehicle.max_jerk_m_s3 / peaks.jerk
    ratio = max(1.0, peaks.speed / vehicle.max_speed_m_s, peaks.climb / vehicle.max_climb_m_s,
                peaks.descent / vehicle.max_descent_m_s, math.sqrt(peaks.accel / vehicle.max_accel_m_s2),
                math.cbrt(peaks.jerk / vehicle.max_jerk_m_s3))
    if ratio > 1.0:
        k = ratio * (1.0 + 1e-9)
        t, v, ac, route_times, h = t * k, v / k, ac / k**2, route_times * k, h * k
        peaks = Maxima(peaks.speed / k, peaks.accel / k**2, peaks.jerk / k**3, peaks.climb / k, peaks.descent / k)
    ctrl = hermite_control_points(p, v, ac, h)
    dense = dense_samples(ctrl, h, spacing_m, rate_hz)
    bad = offending_segments(dense, world, len(h), obstacles)
    traj = Trajectory.from_knots(t, p, v, ac, waypoint_knots=np.zeros(0, np.int64), mode="smooth")
    traj = replace(traj, route=wp.copy(), route_times_s=route_times)
    clearance, clearance_to = min_clearance(world, dense.pos, Obstacles.from_world(world, raw=True))
    report = TrajectoryReport(
        mode="smooth", duration_s=traj.duration_s, max_speed_m_s=peaks.speed, max_accel_m_s2=peaks.accel,
        speed_limit_m_s=vehicle.max_speed_m_s, accel_limit_m_s2=vehicle.max_accel_m_s2, min_clearance_m=clearance,
        clearance_to=clearance_to, n_waypoints=len(wp), n_knots=len(t), inserted_knots=0, rest_waypoints=0,
        repair_rounds=0, dense_samples=len(dense.pos), max_sample_spacing_m=dense.spacing_m,
        max_chord_error_m=dense.chord_error_m, samples_10hz=samples_json(traj, 10.0), **limit_fields(peaks, vehicle),
        length_m=float(np.sum(np.linalg.norm(np.diff(dense.pos, axis=0), axis=1))), stops=stops)
    bad_points = dense.pos[np.isin(dense.seg, bad)] if len(bad) else np.zeros((0, 3))
    return replace(traj, report=report), bad_points
