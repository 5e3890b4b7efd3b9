"""The calibration experiments of the simulated vehicle, and the SITL figures they are compared with.

The experiments are the ones flown on the real SITL autopilots (loopback, offboard, setpoints at 20 Hz,
the vehicle's own LOCAL_POSITION_NED): hover at a fixed setpoint 3 m up for 15 s; a straight 20 m
line, quintic rest to rest at 2 m/s peak, with position + velocity + acceleration setpoints and with
positions only. Here they are flown on the vehicle model itself (:class:`~uavgso.sim.dynamics.Multicopter`,
stepped at 100 Hz in vehicle time, no link), so they are exact and deterministic for a seed and take
milliseconds; ``benchmarks/calibrate_sim.py --link`` flies them over MAVLink against ``SimVehicle`` too.

Figures (all from the position the vehicle reports, sampled at 50 Hz):

* hover wander: distance of the reported position from the setpoint, max and RMS over the 15 s, and the
  largest excursion per axis (N, E, D); and how far the truth strays (horizontally) and the height
  estimate is from the true height;
* lag: the time shift of the reference that best explains the flown track (least RMS distance between the
  reported position at ``t`` and the reference at ``t - lag``); time error: the distance from the reference
  at the same time (RMS, max, while the reference moves); line distance: from the straight line (RMS, max);
* corner: a blended 90-degree corner at 1.5 m/s (10 m legs, 3 m up, the project's blend trajectory through
  the corner point): the largest distance of the track from the planned path within 3 m of the corner;
* liftoff (to 3 m, with the position bias turned off to see the jump apart from it): the height
  estimate's jump (largest distance from the true height in the 10 s after liftoff), and how long after
  liftoff it is back within 0.2 m of the true height for good; low hover:
  the largest height error of the reported position hovering at 1 m for 60 s.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from .config import SimConfig
from .dynamics import DelayLine, Multicopter, Target

FloatArray = NDArray[np.float64]
#: A reference trajectory: times (N,) -> positions, velocities, accelerations (N, 3), NED.
Reference = Callable[[FloatArray], tuple[FloatArray, FloatArray, FloatArray]]

STEP_S = 0.01
RATE_HZ = 20.0
TELEMETRY_HZ = 50.0
HOVER_ALT_M = 3.0
HOVER_S = 15.0
WARMUP_S = 20.0  # after liftoff, before a measurement: the drift has reached its steady state
LINE_M = 20.0
LINE_PEAK_M_S = 2.0
QUINTIC_PEAK = 1.875  # peak speed of a rest-to-rest quintic, in units of length / duration
MAX_LAG_S = 2.5

#: What was measured on the SITL autopilots (ranges over repeated runs; None: not measured).
SITL_FIGURES: dict[str, dict[str, tuple[float, float] | None]] = {
    "px4-sih": {
        "hover_max_m": (0.30, 0.55), "hover_rms_m": (0.24, 0.30),
        "hover_axis_max_n_m": (0.3, 0.3), "hover_axis_max_e_m": (0.4, 0.4), "hover_axis_max_d_m": (0.2, 0.3),
        "hover_true_h_max_m": (0.7, 0.9), "hover_height_vs_truth_max_m": (1.0, 1.0),
        "lag_ff_s": (0.25, 0.35), "time_error_rms_ff_m": (0.66, 0.72), "time_error_max_ff_m": (1.0, 1.1),
        "line_rms_ff_m": (0.36, 0.48), "line_max_ff_m": (0.72, 0.99),
        "lag_pos_s": (1.25, 1.35),
        "liftoff_jump_m": (1.5, 1.5), "liftoff_settle_s": (8.0, 8.0), "low_hover_max_m": (1.0, 1.0),
        "corner_max_m": (0.55, 0.55),
    },
    "ardupilot-sitl": {
        # the Map 1 flight (rest-to-rest quintic legs, 1.5 m/s, 1 m/s^2); no hover or lag measured
        "map1_time_error_rms_m": (0.07, 0.07), "map1_time_error_max_m": (0.19, 0.19),
        "map1_path_rms_m": (0.035, 0.035), "map1_path_max_m": (0.13, 0.13),
    },
}


@dataclass
class Flown:
    """Telemetry of one experiment, from the start of the measurement (t = 0)."""

    t: FloatArray
    est: FloatArray
    true: FloatArray
    ref: FloatArray
    events: dict[str, float] = field(default_factory=dict)


def quintic_line(start: Sequence[float], end: Sequence[float], peak_m_s: float) -> tuple[Reference, float]:
    """A rest-to-rest quintic from ``start`` to ``end`` (NED) peaking at ``peak_m_s``, and its duration."""
    a, b = np.asarray(start, float), np.asarray(end, float)
    length = float(np.linalg.norm(b - a))
    duration = QUINTIC_PEAK * length / peak_m_s
    u = (b - a) / length

    def ref(t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        t = np.asarray(t, dtype=np.float64)
        s = np.clip(t / duration, 0.0, 1.0)[:, None]
        inside = ((t > 0.0) & (t < duration))[:, None]
        pos = a + u * length * (10 * s**3 - 15 * s**4 + 6 * s**5)
        vel = u * length / duration * (30 * s**2 - 60 * s**3 + 30 * s**4) * inside
        acc = u * length / duration**2 * (60 * s - 180 * s**2 + 120 * s**3) * inside
        return pos, vel, acc

    return ref, duration


def legs(points: Sequence[Sequence[float]], peak_m_s: float, accel_m_s2: float) -> tuple[Reference, float]:
    """Rest-to-rest quintic legs through ``points`` (NED), each within ``peak_m_s`` and ``accel_m_s2``."""
    pts = [np.asarray(p, float) for p in points]
    pieces: list[tuple[float, Reference, float]] = []
    t0 = 0.0
    for a, b in zip(pts, pts[1:]):
        length = float(np.linalg.norm(b - a))
        peak = min(peak_m_s, math.sqrt(accel_m_s2 * length / 5.7735))  # quintic peak accel 5.7735 L / T^2
        piece, duration = quintic_line(a, b, peak)
        pieces.append((t0, piece, duration))
        t0 += duration
    starts = np.array([p[0] for p in pieces])

    def ref(t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        t = np.asarray(t, dtype=np.float64)
        which = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(pieces) - 1)
        out = [np.zeros((len(t), 3)) for _ in range(3)]
        for i, (start, piece, _) in enumerate(pieces):
            sel = which == i
            if sel.any():
                for o, v in zip(out, piece(t[sel] - start)):
                    o[sel] = v
        return out[0], out[1], out[2]

    return ref, t0


def hold(position: Sequence[float]) -> Reference:
    p = np.asarray(position, float)

    def ref(t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        n = len(np.asarray(t))
        return np.tile(p, (n, 1)), np.zeros((n, 3)), np.zeros((n, 3))

    return ref


def fly(config: SimConfig, reference: Reference, duration_s: float, *, seed: int = 0,
        rng: np.random.Generator | None = None, feed_forward: bool = True, warmup_s: float = WARMUP_S,
        rate_hz: float = RATE_HZ) -> Flown:
    """Take off to ``reference(0)`` (position setpoints at ``rate_hz``), hover ``warmup_s`` after liftoff, then
    stream ``reference`` for ``duration_s`` (position, velocity and acceleration, or positions only) and
    record the reported and true positions at 50 Hz, from liftoff on. The ground is at NED z = 0."""
    m = Multicopter(config, (0.0, 0.0, 0.0), 0.0, rng if rng is not None else np.random.default_rng(seed))
    m.arm()
    delay: DelayLine[Target] = DelayLine(config.setpoint_delay_s)
    start = tuple(float(v) for v in reference(np.zeros(1))[0][0])
    period = 1.0 / rate_hz
    every = max(1, round(1.0 / (TELEMETRY_HZ * STEP_S)))
    per_setpoint = max(1, round(period / STEP_S))
    k = 0
    t = 0.0
    t_measure: float | None = None
    end: float | None = None
    k0 = 0
    stream: list[Target] = []
    times: list[float] = []
    est: list[tuple[float, float, float]] = []
    true: list[tuple[float, float, float]] = []
    events: dict[str, float] = {}
    liftoff: float | None = None
    while end is None or t < end - 1e-9:
        if k % per_setpoint == 0:
            if t_measure is None:
                target = Target(start)
            else:
                target = stream[min((k - k0) // per_setpoint, len(stream) - 1)]
            delay.push(t, target)
        t = (k + 1) * STEP_S
        m.step(t, STEP_S, delay.at(t), True)
        k += 1
        if liftoff is None and not m.landed:
            liftoff = events["liftoff_s"] = t
        if t_measure is None and liftoff is not None and t - liftoff >= warmup_s:
            t_measure = events["measure_s"] = t
            end = t + duration_s
            k0 = -(-k // per_setpoint) * per_setpoint  # the next setpoint's step
            sent = (k0 + per_setpoint * np.arange(int(duration_s / period) + 2)) * STEP_S - t_measure
            pos, vel, acc = reference(sent)
            stream = [Target(tuple(p), tuple(v), tuple(a)) if feed_forward else Target(tuple(p))
                      for p, v, a in zip(pos.tolist(), vel.tolist(), acc.tolist())]
        if liftoff is not None and k % every == 0:
            times.append(t)
            est.append(m.est_position)
            true.append(m.position)
    assert t_measure is not None
    t_rel = np.array(times) - t_measure
    ref = np.where((t_rel >= 0)[:, None], reference(np.maximum(t_rel, 0.0))[0], np.array(start))
    return Flown(t_rel, np.array(est), np.array(true), ref, events)


# ---------------------------------------------------------------------------------------------- figures

def hover_figures(flown: Flown) -> dict[str, float]:
    """Wander of the reported position from the setpoint during the measurement (t >= 0)."""
    sel = flown.t >= 0
    err = flown.est[sel] - flown.ref[sel]
    dist = np.linalg.norm(err, axis=1)
    true_err = flown.true[sel] - flown.ref[sel]
    axis = np.abs(err).max(axis=0)
    return {"hover_max_m": float(dist.max()), "hover_rms_m": float(np.sqrt(np.mean(dist**2))),
            "hover_axis_max_n_m": float(axis[0]), "hover_axis_max_e_m": float(axis[1]),
            "hover_axis_max_d_m": float(axis[2]),
            "hover_true_h_max_m": float(np.linalg.norm(true_err[:, :2], axis=1).max()),
            "hover_height_vs_truth_max_m": float(np.abs(flown.est[sel, 2] - flown.true[sel, 2]).max())}


def _tabulate(reference: Reference, t0: float, t1: float, step_s: float = STEP_S) -> tuple[FloatArray, FloatArray]:
    grid = np.arange(t0, t1 + step_s, step_s)
    return grid, reference(grid)[0]


def _interp(grid: FloatArray, table: FloatArray, times: FloatArray) -> FloatArray:
    return np.stack([np.interp(times, grid, table[:, i]) for i in range(3)], axis=1)


def best_lag_s(flown: Flown, reference: Reference, window_s: float, step_s: float = 0.01) -> float:
    """The time shift (0..2.5 s) of the reference that best explains the track over ``[0, window_s]``."""
    sel = (flown.t >= 0) & (flown.t <= window_s)
    t, p = flown.t[sel], flown.est[sel]
    grid, table = _tabulate(reference, -MAX_LAG_S - step_s, window_s + step_s)
    best, best_rms = 0.0, math.inf
    for lag in np.arange(0.0, MAX_LAG_S + 1e-9, step_s):
        r = _interp(grid, table, t - lag)
        rms = float(np.sqrt(np.mean(np.sum((p - r) ** 2, axis=1))))
        if rms < best_rms:
            best, best_rms = float(lag), rms
    return best


def line_figures(flown: Flown, reference: Reference, duration_s: float, suffix: str) -> dict[str, float]:
    """Lag (best shift), time error and distance from the line while the reference moves."""
    sel = (flown.t >= 0) & (flown.t <= duration_s)
    p, r = flown.est[sel], flown.ref[sel]
    time_err = np.linalg.norm(p - r, axis=1)
    a, b = reference(np.array([0.0, duration_s]))[0]
    u = (b - a) / np.linalg.norm(b - a)
    rel = p - a
    off = rel - np.outer(rel @ u, u)
    line = np.linalg.norm(off, axis=1)
    return {f"lag_{suffix}_s": best_lag_s(flown, reference, duration_s + MAX_LAG_S),
            f"time_error_rms_{suffix}_m": float(np.sqrt(np.mean(time_err**2))),
            f"time_error_max_{suffix}_m": float(time_err.max()),
            f"line_rms_{suffix}_m": float(np.sqrt(np.mean(line**2))), f"line_max_{suffix}_m": float(line.max())}


def path_figures(flown: Flown, points: Sequence[Sequence[float]], duration_s: float) -> dict[str, float]:
    """Time error and distance from the polyline through ``points`` (the Map 1 legs)."""
    sel = (flown.t >= 0) & (flown.t <= duration_s)
    p, r = flown.est[sel], flown.ref[sel]
    time_err = np.linalg.norm(p - r, axis=1)
    pts = np.asarray(points, float)
    dist = np.full(len(p), np.inf)
    for a, b in zip(pts, pts[1:]):
        d = b - a
        s = np.clip((p - a) @ d / max(float(d @ d), 1e-12), 0.0, 1.0)
        dist = np.minimum(dist, np.linalg.norm(p - (a + np.outer(s, d)), axis=1))
    return {"map1_time_error_rms_m": float(np.sqrt(np.mean(time_err**2))),
            "map1_time_error_max_m": float(time_err.max()),
            "map1_path_rms_m": float(np.sqrt(np.mean(dist**2))), "map1_path_max_m": float(dist.max())}


def liftoff_figures(config: SimConfig, seed: int) -> dict[str, float]:
    """Taking off to 3 m: the height estimate's jump at liftoff (largest distance from the true height in
    the 10 s after liftoff) and when it is back within 0.2 m of the true height for good (in the 20 s after
    liftoff); and the largest height error of a 60 s hover at 1 m."""
    out: dict[str, float] = {}
    warmup = 20.0
    # the jump seen apart from the (slow, larger) position bias, which is turned off for this flight
    jump_only = config.replace(drift_position_sigma_m=0.0, drift_position_sigma_z_m=0.0)
    flown = fly(jump_only, hold((0.0, 0.0, -HOVER_ALT_M)), 0.0, seed=seed, warmup_s=warmup)
    t = flown.t + warmup  # seconds since liftoff
    first = t <= 10.0
    out["liftoff_jump_m"] = float(np.abs(flown.est[first, 2] - flown.true[first, 2]).max())
    off = np.flatnonzero(np.abs(flown.est[:, 2] - flown.true[:, 2]) > 0.2)
    out["liftoff_settle_s"] = float(t[off[-1]]) if off.size else 0.0
    low = fly(config, hold((0.0, 0.0, -1.0)), 60.0, seed=seed, warmup_s=10.0)
    sel = low.t >= 0
    out["low_hover_max_m"] = float(np.abs(low.est[sel, 2] + 1.0).max())
    return out


def corner_reference() -> tuple[Reference, float, FloatArray, FloatArray]:
    """The blended corner (NED): reference, duration, the planned path densely sampled, the corner point."""
    from ..geometry import World
    from ..spec import VehicleSpec
    from ..trajectory import plan_trajectory

    enu = np.array([[0.0, 0.0, HOVER_ALT_M], [10.0, 0.0, HOVER_ALT_M], [10.0, 10.0, HOVER_ALT_M]])
    world = World((), (), (), np.array([-5.0, -5.0, 0.0]), np.array([15.0, 15.0, 6.0]), 0.0)
    vehicle = VehicleSpec(cruise_speed_m_s=1.5, max_speed_m_s=1.5, max_accel_m_s2=2.0)
    traj = plan_trajectory(enu, world, vehicle, mode="blend")

    def ned(a: FloatArray) -> FloatArray:
        return np.stack([a[:, 1], a[:, 0], -a[:, 2]], axis=1)

    def ref(t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        return ned(traj.evaluate(t, 0)), ned(traj.evaluate(t, 1)), ned(traj.evaluate(t, 2))

    dense = ned(traj.evaluate(np.linspace(0.0, traj.duration_s, 4000), 0))
    return ref, traj.duration_s, dense, ned(enu[1:2])[0]


def corner_figures(flown: Flown, dense: FloatArray, corner: FloatArray) -> dict[str, float]:
    sel = (flown.t >= 0) & (np.linalg.norm(flown.est - corner, axis=1) < 3.0)
    p = flown.est[sel]
    a, d = dense[:-1], np.diff(dense, axis=0)
    dd = np.maximum(np.einsum("ij,ij->i", d, d), 1e-18)
    dist = np.full(len(p), np.inf)
    for i in range(0, len(p), 64):
        rel = p[i:i + 64, None, :] - a[None]
        s = np.clip(np.einsum("mij,ij->mi", rel, d) / dd, 0.0, 1.0)
        gap = rel - s[..., None] * d[None]
        dist[i:i + 64] = np.sqrt(np.einsum("mij,mij->mi", gap, gap).min(axis=1))
    return {"corner_max_m": float(dist.max())}


def run_experiments(config: SimConfig, seed: int = 0, *, liftoff: bool = True, corner: bool = False,
                    map1_legs_ned: Sequence[Sequence[float]] | None = None) -> dict[str, float]:
    """Every figure of one profile for one seed (``map1_legs_ned``: also fly these rest-to-rest legs at
    1.5 m/s and 1 m/s^2, as the ArduPilot SITL flight of Map 1 did)."""
    start = (0.0, 0.0, -HOVER_ALT_M)
    figures = hover_figures(fly(config, hold(start), HOVER_S, seed=seed))
    ref, duration = quintic_line(start, (LINE_M, 0.0, -HOVER_ALT_M), LINE_PEAK_M_S)
    tail = MAX_LAG_S + 0.5
    figures.update(line_figures(fly(config, ref, duration + tail, seed=seed), ref, duration, "ff"))
    figures.update(line_figures(fly(config, ref, duration + tail, seed=seed, feed_forward=False), ref, duration,
                                "pos"))
    if liftoff:
        figures.update(liftoff_figures(config, seed))
    if corner:
        ref, duration, dense, point = corner_reference()
        figures.update(corner_figures(fly(config, ref, duration + 3.0, seed=seed), dense, point))
    if map1_legs_ned is not None:
        ref, duration = legs(map1_legs_ned, 1.5, 1.0)
        figures.update(path_figures(fly(config, ref, duration + 1.0, seed=seed, warmup_s=10.0), map1_legs_ned,
                                    duration))
    return figures


def summary(config: SimConfig, seeds: Sequence[int], **options: object) -> dict[str, tuple[float, float, float]]:
    """Mean, min and max of each figure over ``seeds``."""
    runs = [run_experiments(config, s, **options) for s in seeds]  # type: ignore[arg-type]
    keys = sorted({k for r in runs for k in r})
    return {k: (float(np.mean([r[k] for r in runs if k in r])), float(min(r[k] for r in runs if k in r)),
                float(max(r[k] for r in runs if k in r))) for k in keys}
