"""What an offboard flight achieved, measured from the vehicle's own LOCAL_POSITION_NED.

Tracking error: each position received during the trajectory phase is compared with the trajectory's
setpoint position at the same trajectory time (the position's arrival time, in vehicle seconds since
the phase's first setpoint; setpoints are interpolated linearly, far below a millimetre off at 20 Hz).
Clearance: the whole flown track (positions from the mode switch to the stop), mapped back to the plan's
ENU frame, against the raw obstacles (``World.clearance``); points inside the obstacles inflated by the
safety margin are counted too. Deviation: each track point's distance from the planned path (the
corridor's polyline). A flight is *safe* when no track point entered an inflated obstacle and none left
the corridor; ``uavgso fly`` exits 7 for any other.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from .corridor import Corridor
from .frames import LocalFrame
from .streamer import PhaseLog, StreamLog

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class FlightReport:
    backend: str
    autopilot: str
    frame: str
    outcome: str
    trajectory_s: float
    lead_in_s: float
    wall_s: float
    setpoints_sent: int
    rate_hz: float
    time_scale: float
    late_ticks: int
    skipped_ticks: int
    worst_late_ms: float
    tracking_samples: int
    tracking_max_m: float
    tracking_rms_m: float
    min_clearance_m: float
    planned_min_clearance_m: float | None
    track_points_in_obstacles: int
    goal_distance_m: float
    reached_goal: bool
    acceptance_radius_m: float
    final_mode: str
    hold_confirmed: bool
    clock_ratio: float | None
    corridor_m: float
    max_deviation_m: float
    rms_deviation_m: float
    violation: str | None
    flown_enu: FloatArray = field(repr=False)
    flown_vehicle_s: FloatArray = field(repr=False)

    @property
    def safe(self) -> bool:
        """No track point inside an inflated obstacle or outside the corridor."""
        return (self.violation is None and self.track_points_in_obstacles == 0
                and not self.max_deviation_m > self.corridor_m)

    def lines(self) -> list[str]:
        """The human-readable report (one fact per line)."""
        speed = f", vehicle clock {self.time_scale:g}x" if self.time_scale != 1 else ""
        out = [
            f"offboard flight ({self.backend}, {self.autopilot}): {self.outcome}; {self.trajectory_s:.1f} s of "
            f"trajectory after a {self.lead_in_s:.1f} s lead-in, {self.wall_s:.1f} s wall{speed}",
            f"setpoints: {self.setpoints_sent} sent at {self.rate_hz:g} Hz ({self.late_ticks} late, "
            f"{self.skipped_ticks} skipped, worst {self.worst_late_ms:.1f} ms late)",
            f"tracking error: max {self.tracking_max_m:.3f} m, RMS {self.tracking_rms_m:.3f} m over "
            f"{self.tracking_samples} LOCAL_POSITION_NED samples",
            f"flown track: min clearance {self.min_clearance_m:.3f} m"
            + (f" (planned {self.planned_min_clearance_m:.3f} m)" if self.planned_min_clearance_m is not None else "")
            + f", {self.track_points_in_obstacles} points inside inflated obstacles",
            f"deviation from the planned path: max {self.max_deviation_m:.3f} m, RMS {self.rms_deviation_m:.3f} m "
            f"(corridor {self.corridor_m:g} m): {'safe' if self.safe else 'UNSAFE'}",
            f"goal: {'reached' if self.reached_goal else 'NOT reached'}, {self.goal_distance_m:.3f} m away "
            f"(acceptance radius {self.acceptance_radius_m:g} m)",
            f"ended in {self.final_mode or 'an unknown mode'} "
            f"({'hold confirmed' if self.hold_confirmed else 'hold not confirmed'}); frame: {self.frame}",
        ]
        return out

    def to_json(self) -> dict[str, object]:
        keys = ("backend", "autopilot", "frame", "outcome", "trajectory_s", "lead_in_s", "wall_s", "setpoints_sent",
                "rate_hz", "time_scale", "late_ticks", "skipped_ticks", "worst_late_ms", "tracking_samples",
                "tracking_max_m", "tracking_rms_m", "min_clearance_m", "planned_min_clearance_m",
                "track_points_in_obstacles", "goal_distance_m", "reached_goal", "acceptance_radius_m", "final_mode",
                "hold_confirmed", "clock_ratio", "corridor_m", "max_deviation_m", "rms_deviation_m", "violation",
                "safe")
        return {k: getattr(self, k) for k in keys}


def _phase(log: StreamLog, name: str) -> PhaseLog | None:
    return next((p for p in log.phases if p.name == name), None)


def tracking_errors(log: StreamLog, phase_name: str = "trajectory") -> FloatArray:
    """Distances (m) between each position received during a phase and the setpoint due then."""
    phase = _phase(log, phase_name)
    if phase is None or math.isnan(phase.started_wall_s):
        return np.zeros(0)
    end = phase.ended_wall_s if not math.isnan(phase.ended_wall_s) else math.inf
    series = phase.series
    errors = []
    for sample in log.positions:
        if not phase.started_wall_s <= sample.wall_s <= end:
            continue
        t = (sample.wall_s - phase.started_wall_s) * log.time_scale
        ref = [np.interp(t, series.t_s, series.position_ned_m[:, k]) for k in range(3)]
        errors.append(math.dist(sample.position_ned_m, ref))
    return np.asarray(errors, dtype=np.float64)


def flown_track(log: StreamLog) -> tuple[FloatArray, FloatArray]:
    """Local-NED positions (N, 3) from the mode switch to the stop, and their vehicle times from the switch."""
    begin = log.mode_requested_wall_s if not math.isnan(log.mode_requested_wall_s) else log.prestream_started_wall_s
    end = log.stopped_wall_s if not math.isnan(log.stopped_wall_s) else math.inf
    picked = [s for s in log.positions if begin <= s.wall_s <= end]
    if not picked:
        return np.zeros((0, 3)), np.zeros(0)
    pos = np.array([s.position_ned_m for s in picked], dtype=np.float64)
    times = (np.array([s.wall_s for s in picked]) - begin) * log.time_scale
    return pos, times


def build_report(log: StreamLog, frame: LocalFrame, corridor: Corridor, *, acceptance_radius_m: float,
                 planned_min_clearance_m: float | None = None) -> FlightReport:
    """The report of one streamed flight (complete or aborted)."""
    errors = tracking_errors(log)
    ned, times = flown_track(log)
    enu = frame.ned_to_enu(ned) if len(ned) else np.zeros((0, 3))
    world = corridor.world
    clearance = float(world.clearance(enu).min()) if len(enu) else math.nan
    inside = int(world.inside_inflated(enu).sum()) if len(enu) else 0
    deviation = corridor.deviation(enu) if len(enu) else np.zeros(0)
    lead = _phase(log, "lead-in")
    traj = _phase(log, "trajectory")
    end = log.stopped_wall_s if not math.isnan(log.stopped_wall_s) else log.prestream_started_wall_s
    return FlightReport(
        backend=log.backend, autopilot=log.autopilot, frame=frame.describe(), outcome=log.outcome,
        trajectory_s=traj.series.duration_s if traj else 0.0, lead_in_s=lead.series.duration_s if lead else 0.0,
        wall_s=float(end - log.prestream_started_wall_s) if not math.isnan(end) else 0.0,
        setpoints_sent=log.sent, rate_hz=log.rate_hz, time_scale=log.time_scale, late_ticks=log.stats.late,
        skipped_ticks=log.stats.skipped, worst_late_ms=log.stats.worst_late_s * 1000.0,
        tracking_samples=len(errors), tracking_max_m=float(errors.max()) if len(errors) else math.nan,
        tracking_rms_m=float(np.sqrt(np.mean(errors**2))) if len(errors) else math.nan,
        min_clearance_m=clearance, planned_min_clearance_m=planned_min_clearance_m, track_points_in_obstacles=inside,
        goal_distance_m=log.goal_distance_m, reached_goal=log.reached_goal, acceptance_radius_m=acceptance_radius_m,
        final_mode=log.final_mode, hold_confirmed=log.hold_confirmed, clock_ratio=log.clock_ratio,
        corridor_m=corridor.bound_m, max_deviation_m=float(deviation.max()) if len(deviation) else math.nan,
        rms_deviation_m=float(np.sqrt(np.mean(deviation**2))) if len(deviation) else math.nan,
        violation=log.violation, flown_enu=enu, flown_vehicle_s=times)
