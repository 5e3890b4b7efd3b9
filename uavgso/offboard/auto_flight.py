"""``uavgso fly --mode auto``: the planned path flown by the autopilot's own mission navigation, watched
against its corridor.

1. wait for the vehicle's position (it must stand on the ground, disarmed), read its local origin and home
   (GPS_GLOBAL_ORIGIN + HOME_POSITION: an AUTO mission is geodetic, so the vehicle needs a global position)
   and find where it stands in the plan's ENU frame: the launch point;
2. the flight path: launch point, straight up to the takeoff point, the lead-in to the plan's start, then
   the planned waypoints to the goal (:func:`flight_path`). The lead-in is straight when that is clear of
   the obstacles (inflated by the planning margin, as the plan is), else planned on the mission's grid;
3. the mission end must be clear too: RTL climbs above the goal and descends above home, LAND descends
   below the goal (:func:`check_end`);
4. compile it for this autopilot (:func:`uavgso.mission.compiler.compile_flight_plan`: takeoff where the
   vehicle stands, a hold at every corner, the cruise speed, a fixed yaw), upload it and read it back;
5. fly it (:func:`uavgso.offboard.mission_flight.fly_mission`): every LOCAL_POSITION_NED is mapped to plan
   ENU with the same :class:`~uavgso.offboard.frames.LocalFrame` as offboard flights use (re-read after
   arming, when both autopilots reset their home) and checked against the :class:`Corridor` (the flight
   path, ``corridor_m``, the obstacles inflated by the safety margin). The first violation commands hold,
   waits for it to be confirmed and ends the flight with exit 7. After the goal, an RTL is the autopilot's
   own flight home: only the inflated obstacles are checked then; a LAND descends on the path (checked);
6. the report (:class:`AutoFlightReport`): outcome, items passed, duration, deviation of the flown track
   from the flight path (max, RMS, up to the goal), min clearance and points inside inflated obstacles.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from ..autopilot.mavlink import MAV_CMD_DO_SET_HOME
from ..autopilot.navigation import navigation_for
from ..errors import FlightError, MissionFileError, PlanningError, UsageError
from ..geometry import World
from ..mission.compiler import MIN_TAKEOFF_ALT_M, compile_flight_plan
from ..mission.items import MissionPlan
from ..spec import MissionSpec
from .accuracy import check_position_accuracy
from .backend import PositionSample, fresh_position
from .corridor import Corridor, polyline_distance
from .frames import LocalFrame, frame_from_vehicle
from .mission_flight import MissionAborted, MissionFlightReport, fly_mission
from .pymavlink_backend import PymavlinkBackend

log = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]
StageFn = Callable[[str], None]

#: Within this horizontal distance of the start's ground point the vehicle takes off straight to the start.
_AT_START_M = 0.05


@dataclass(frozen=True, slots=True)
class AutoOptions:
    """How to fly in AUTO. ``corridor_m`` is the bound on the distance from the flight path; times are
    vehicle seconds except the link, command and hold timeouts (wall seconds, they are about the link)."""

    corridor_m: float
    time_scale: float = 1.0
    timeout_s: float = 900.0
    link_timeout_s: float = 1.5
    command_timeout_s: float = 5.0
    geo_timeout_s: float = 3.0
    hold_timeout_s: float = 3.0
    max_lead_in_m: float = 5.0
    speed_m_s: float | None = None
    yaw_deg: float = 0.0
    check_accuracy: bool = True  # refuse where the vehicle's stated position accuracy exceeds the margin

    def __post_init__(self) -> None:
        if not (self.corridor_m > 0 and math.isfinite(self.corridor_m)):
            raise UsageError(f"the corridor bound must be a positive number of metres, got {self.corridor_m:g}")
        if not (self.time_scale > 0 and math.isfinite(self.time_scale)):
            raise UsageError(f"--speedup must be positive, got {self.time_scale:g}")


@dataclass(frozen=True)
class FlightPath:
    """The polyline flown: ``points`` (K, 3) plan ENU, [0] the launch point on the ground, [1] the takeoff
    point above it, ``start_index`` where the plan's start is; ``lead_in`` says how the start is reached."""

    points: FloatArray
    start_index: int
    lead_in: str


def _wide_world(world: World, extra: FloatArray, pad_m: float) -> World:
    """The world with its bounds widened to contain ``extra`` points (plus ``pad_m``)."""
    lo = np.minimum(world.bounds_lo, extra.min(axis=0) - pad_m)
    hi = np.maximum(world.bounds_hi, extra.max(axis=0) + pad_m)
    lo[2], hi[2] = min(world.bounds_lo[2], 0.0), world.bounds_hi[2]
    return dataclasses.replace(world, bounds_lo=lo, bounds_hi=hi)


def _grid_lead_in(spec: MissionSpec, takeoff: FloatArray, start: FloatArray) -> FloatArray:
    """Waypoints from ``takeoff`` to ``start`` planned on the mission's grid (shortest path, widened bounds)."""
    from ..pipeline import problem_for, solve
    from ..waypoints import extract_waypoints

    step = max(spec.grid.steps)
    lo = np.minimum(np.array(spec.bounds.min), takeoff - 2 * step)
    hi = np.maximum(np.array(spec.bounds.max), takeoff + 2 * step)
    lo[2] = spec.bounds.min[2]
    bounds = {"min": [float(v) for v in lo], "max": [float(v) for v in hi]}
    lead = spec.model_copy(update={"bounds": type(spec.bounds)(**bounds), "start": tuple(map(float, takeoff)),
                                   "goal": tuple(map(float, start))})
    try:
        problem = problem_for(lead, "dijkstra")
        result = solve(lead, "dijkstra", 0, problem)
    except (MissionFileError, PlanningError) as exc:
        raise FlightError(f"no collision-free lead-in from the takeoff point {np.round(takeoff, 2).tolist()} to "
                          f"the plan's start: {exc}") from None
    if not result.reached:
        raise FlightError(f"no collision-free lead-in from the takeoff point {np.round(takeoff, 2).tolist()} "
                          "to the plan's start")
    return extract_waypoints(result.path, problem.world, start=takeoff, goal=start)


def flight_path(spec: MissionSpec, waypoints: FloatArray, launch_enu: Sequence[float], *,
                max_lead_in_m: float = 5.0) -> FlightPath:
    """The path the AUTO mission flies from a vehicle standing at ``launch_enu`` (its z is ignored: the
    ground) through ``waypoints`` (the plan's, [0] = start, [-1] = goal).

    Takeoff straight up to the start's height (at least 1 m) and a straight lead-in when both are clear of
    the obstacles inflated by the planning margin; else straight up to 1 m and a lead-in planned on the
    mission's grid. FlightError if the vehicle stands where it cannot take off or reach the start.
    """
    wps = np.asarray(waypoints, dtype=np.float64).reshape(-1, 3)
    start = wps[0]
    launch = np.array([float(launch_enu[0]), float(launch_enu[1]), 0.0])
    horizontal = float(np.hypot(*(start[:2] - launch[:2])))
    if horizontal > max_lead_in_m:
        raise FlightError(f"the vehicle stands {horizontal:.1f} m from the plan's start (more than the "
                          f"{max_lead_in_m:g} m lead-in allowed): bring it closer, or check the mission's home")
    world = _wide_world(World.from_spec(spec), launch[None, :], 2 * max(spec.grid.steps))
    where = np.round(launch[:2], 2).tolist()
    if world.inside_inflated(launch[None, :])[0]:
        raise FlightError(f"the vehicle stands at {where}, inside an obstacle inflated by the planning margin "
                          f"({spec.planning_margin_m:g} m): it cannot take off there safely")

    def clear(a: FloatArray, b: FloatArray) -> bool:
        return bool(world.segments_free(a[None, :], b[None, :])[0])

    height = max(float(start[2]), MIN_TAKEOFF_ALT_M)
    if horizontal <= _AT_START_M and start[2] >= MIN_TAKEOFF_ALT_M and clear(launch, start):
        return FlightPath(np.vstack([launch, wps]), 1, "takeoff straight to the start")
    takeoff = np.array([launch[0], launch[1], height])
    if clear(launch, takeoff) and clear(takeoff, start):
        return FlightPath(np.vstack([launch, takeoff, wps]), 2,
                          f"takeoff to {height:.2f} m, straight lead-in of {horizontal:.2f} m")
    takeoff = np.array([launch[0], launch[1], MIN_TAKEOFF_ALT_M])
    if not clear(launch, takeoff):
        raise FlightError(f"the vehicle at {where} cannot climb to {MIN_TAKEOFF_ALT_M:g} m there: the column "
                          "above it is not clear of the inflated obstacles")
    lead = _grid_lead_in(spec, takeoff, start)
    points = np.vstack([launch, lead, wps[1:]])
    return FlightPath(points, len(lead), f"takeoff to {MIN_TAKEOFF_ALT_M:g} m, lead-in of {len(lead) - 1} "
                                         "legs planned on the grid")


def check_end(spec: MissionSpec, path: FlightPath, world: World) -> None:
    """FlightError if the mission's end cannot be flown clear of ``world``'s obstacles: RTL climbs straight up
    from the goal and descends straight down to the launch point (home), LAND descends below the goal."""
    goal, launch = path.points[-1], path.points[0]
    ceiling = float(max(world.bounds_hi[2], max((float(s.hi[2]) for s in world.inflated), default=0.0))) + 1.0
    columns: list[tuple[str, FloatArray, FloatArray]] = []
    if spec.mission.end == "rtl":
        columns = [("the RTL climb above the goal", goal, np.array([goal[0], goal[1], ceiling])),
                   ("the RTL descent to home", np.array([launch[0], launch[1], ceiling]), launch)]
    elif spec.mission.end == "land":
        columns = [("the landing below the goal", goal, np.array([goal[0], goal[1], 0.0]))]
    wide = _wide_world(world, path.points, 1.0)
    wide = dataclasses.replace(wide, bounds_hi=np.array([wide.bounds_hi[0], wide.bounds_hi[1], ceiling + 1.0]))
    for what, a, b in columns:
        if not wide.segments_free(a[None, :], b[None, :])[0]:
            raise FlightError(f"{what} is not clear of the obstacles inflated by the safety margin: "
                              f"change the mission's end (mission.end) or its goal")


@dataclass(frozen=True)
class AutoFlightReport:
    """The report of an AUTO flight (complete or aborted), in the plan's ENU frame."""

    autopilot: str
    outcome: str
    items_passed: int
    items_total: int
    duration_s: float
    wall_s: float
    time_scale: float
    max_deviation_m: float
    rms_deviation_m: float
    deviation_samples: int
    corridor_m: float
    min_clearance_m: float
    planned_min_clearance_m: float | None
    track_points_in_obstacles: int
    safety_margin_m: float
    landed: bool
    final_mode: str
    hold_confirmed: bool
    frame: str
    lead_in: str
    compiled: dict[str, object]
    started_wall_s: float
    goal_wall_s: float | None
    ended_wall_s: float
    flown_enu: FloatArray = field(repr=False)
    path_enu: FloatArray = field(repr=False)

    @property
    def safe(self) -> bool:
        """No position inside an inflated obstacle, none farther from the flight path than the corridor."""
        return self.track_points_in_obstacles == 0 and not self.max_deviation_m > self.corridor_m

    def lines(self) -> list[str]:
        speed = f", vehicle clock {self.time_scale:g}x" if self.time_scale != 1 else ""
        c = self.compiled
        return [
            f"auto flight ({self.autopilot}): {self.outcome}; {self.items_passed}/{self.items_total} mission items "
            f"passed in {self.duration_s:.1f} s ({self.wall_s:.1f} s wall{speed})",
            f"deviation from the flight path: max {self.max_deviation_m:.3f} m, RMS {self.rms_deviation_m:.3f} m "
            f"over {self.deviation_samples} LOCAL_POSITION_NED samples up to the goal (corridor {self.corridor_m:g} m)",
            f"flown track: min clearance {self.min_clearance_m:.3f} m"
            + (f" (planned {self.planned_min_clearance_m:.3f} m)" if self.planned_min_clearance_m is not None else "")
            + f", {self.track_points_in_obstacles} points inside obstacles inflated by {self.safety_margin_m:g} m",
            f"mission: {self.lead_in}; {c.get('waypoints')} waypoints, hold {c.get('hold_s')} s at "
            f"{c.get('holds')} corners, speed {c.get('cruise_speed_m_s')} m/s, end {c.get('end')}",
            f"ended in {self.final_mode or 'an unknown mode'}"
            + (", landed and disarmed" if self.landed else "")
            + (" (hold confirmed)" if self.hold_confirmed else "") + f"; frame: {self.frame}",
        ]

    def to_json(self) -> dict[str, object]:
        keys = ("autopilot", "outcome", "items_passed", "items_total", "duration_s", "wall_s", "time_scale",
                "max_deviation_m", "rms_deviation_m", "deviation_samples", "corridor_m", "min_clearance_m",
                "planned_min_clearance_m", "track_points_in_obstacles", "safety_margin_m", "landed", "final_mode",
                "hold_confirmed", "frame", "lead_in", "started_wall_s", "goal_wall_s", "ended_wall_s")
        out: dict[str, object] = {"mode": "auto"}
        out.update({k: _finite(getattr(self, k)) for k in keys})
        out["safe"] = self.safe
        out["compiled"] = {k: v for k, v in self.compiled.items() if k != "flight_path_enu"}
        out["flight_path_enu"] = np.round(self.path_enu, 4).tolist()
        return out


def _finite(value: object) -> object:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


class AutoFlight:
    """One AUTO flight of ``waypoints`` (the plan's, ENU) through ``backend`` (opened by the caller)."""

    def __init__(self, backend: PymavlinkBackend, spec: MissionSpec, waypoints: FloatArray, options: AutoOptions, *,
                 planned_min_clearance_m: float | None = None, on_stage: StageFn | None = None,
                 on_progress: Callable[[str], None] | None = None) -> None:
        self.backend = backend
        self.spec = spec
        self.waypoints = np.asarray(waypoints, dtype=np.float64).reshape(-1, 3)
        self.options = options
        self.planned_min_clearance_m = planned_min_clearance_m
        self._stage = on_stage or (lambda text: log.info("%s", text))
        self._progress = on_progress
        self.world = World.from_spec(spec, margin=spec.safety_margin_m)
        self.frame: LocalFrame | None = None
        self.path: FlightPath | None = None
        self.plan: MissionPlan | None = None
        self.corridor: Corridor | None = None
        self._worst = 0.0
        self._last_shown = 0.0
        self._origin_alt_m = math.nan
        self._ground_amsl_m = math.nan

    # ------------------------------------------------------------------------------------ steps
    def _position(self, timeout_s: float) -> np.ndarray:
        return fresh_position(self.backend, timeout_s)

    def _read_frame(self, ground_down_m: float | None = None) -> LocalFrame:
        """The plan -> local NED mapping from GPS_GLOBAL_ORIGIN; plan height 0 at the vehicle's local D
        ``ground_down_m`` on the ground if given (a mission with AMSL altitudes), else at its home."""
        geo = self.backend.geo(self.options.geo_timeout_s)
        if geo.origin is None:
            raise FlightError("the vehicle sent no GPS_GLOBAL_ORIGIN: an AUTO mission needs a global position "
                              "(GPS); fly offboard with --origin here instead")
        self._origin_alt_m = geo.origin.alt_m
        return frame_from_vehicle(self.spec.home, geo.origin, geo.home, ground_down_m)

    def prepare(self) -> MissionPlan:
        """Steps 1-4 of the module docstring up to the compiled plan (nothing is sent yet)."""
        here = self._position(max(self.options.geo_timeout_s, self.options.link_timeout_s))
        status = self.backend.status()
        if status.armed:
            raise FlightError("the vehicle is armed: --mode auto takes off from the ground with the mission's "
                              "takeoff item; land and disarm it first")
        if self.options.check_accuracy:
            self._stage(check_position_accuracy(self.backend, self.spec.safety_margin_m))
        absolute = navigation_for(self.backend.autopilot).absolute_altitudes
        if absolute:
            self._set_home_here()
        self.frame = self._read_frame(float(here[2]) if absolute else None)
        self._ground_amsl_m = self._origin_alt_m - float(here[2])  # the vehicle's own altitude estimate there
        launch = self.frame.ned_to_enu(here)[0]
        if abs(float(launch[2])) > 1.0:
            log.warning("the vehicle stands %.2f m %s its home: is it on the ground?", abs(launch[2]),
                        "above" if launch[2] > 0 else "below")
        self.path = flight_path(self.spec, self.waypoints, launch, max_lead_in_m=self.options.max_lead_in_m)
        check_end(self.spec, self.path, self.world)
        self.plan = compile_flight_plan(self.path.points, self.spec, self.backend.autopilot,
                                        yaw_deg=self.options.yaw_deg, speed_m_s=self.options.speed_m_s,
                                        ground_amsl_m=self._ground_amsl_m)
        self.corridor = Corridor(self._corridor_polyline(), self.options.corridor_m, self.world)
        return self.plan

    def _set_home_here(self) -> None:
        """MAV_CMD_DO_SET_HOME at the current position, as arming will do. PX4 rejects a mission whose takeoff
        is below its home ("Takeoff altitude below home altitude"), and its home is still where it last armed,
        while its altitude estimate on the ground drifts (1.1 m after three SIH flights)."""
        command = self.backend.command("set home here", MAV_CMD_DO_SET_HOME, 1.0)
        if not command.wait(self.options.command_timeout_s):
            if "UNSUPPORTED" in (command.error or ""):  # then arming sets it; a rejection is caught after upload
                log.warning("the vehicle does not support MAV_CMD_DO_SET_HOME: %s", command.error)
                return
            raise FlightError(f"could not set home where the vehicle stands: {command.error}")

    def _corridor_polyline(self) -> FloatArray:
        assert self.path is not None
        pts = self.path.points
        if self.spec.mission.end == "land":
            pts = np.vstack([pts, [pts[-1][0], pts[-1][1], 0.0]])
        return pts

    def upload(self) -> None:
        """The fence, then the mission, then both read back and compared. This order matters on PX4: it
        checks a new mission against the fence it holds (an earlier mission's fence fails it: "Geofence
        violation for waypoint 5", arming refused), and a fence uploaded after the mission left the mission
        unusable in one run (arming refused, then armed in Mission mode without taking off)."""
        from ..link.transfer import set_current, upload, verify_list
        from ..autopilot.profiles import profile_for
        from ..mission.items import MissionType

        assert self.plan is not None
        conn = self.backend.connection
        started = time.monotonic()
        lists = [(MissionType.FENCE, self.plan.fence), (MissionType.MISSION, self.plan.mission)]
        mark = conn.statustext_count()
        for kind, items in lists:  # an empty fence too: an old one must not stay behind
            upload(conn, items, kind)
        for kind, items in lists:
            verify_list(conn, items, kind)
        rejected = [t for t in conn.statustexts_since(mark) if "rejected" in t.lower() or "check failed" in t.lower()]
        if rejected:  # PX4 accepts the upload, then refuses to fly it
            raise FlightError(f"the vehicle rejected the mission: {'; '.join(rejected)}")
        if not profile_for(self.plan.autopilot).home_item_at_seq0:
            # PX4 starts a mission where its current item points; after an interrupted flight that need not be
            # the takeoff (ArduPilot's MISSION_START names the first item itself)
            set_current(conn, 0)
        self._stage(f"uploaded {len(self.plan.mission)} mission and {len(self.plan.fence)} fence items, "
                    f"read back identical ({time.monotonic() - started:.1f} s)")

    def _on_armed(self) -> None:
        if not navigation_for(self.backend.autopilot).absolute_altitudes:
            self.frame = self._read_frame()  # relative altitudes: home moved to where the vehicle armed
        assert self.frame is not None
        self._stage(f"armed; frame: {self.frame.describe()}")

    def _watch(self, samples: Sequence[PositionSample], after_goal: bool) -> str | None:
        assert self.frame is not None and self.corridor is not None
        enu = self.frame.ned_to_enu([s.position_ned_m for s in samples])
        inside = self.world.inside_inflated(enu)
        if inside.any():
            i = int(np.flatnonzero(inside)[0])
            return self.corridor.violation(enu[i])
        if after_goal and self.spec.mission.end == "rtl":
            return None  # the autopilot's own return: obstacles only
        off = self.corridor.deviation(enu)
        self._worst = max(self._worst, float(off.max()))
        if self._progress is not None and time.monotonic() - self._last_shown > 0.5:
            self._last_shown = time.monotonic()
            self._progress(f"deviation {float(off[-1]):.2f} m (max {self._worst:.2f} m, corridor "
                           f"{self.corridor.bound_m:g} m)")
        bad = np.flatnonzero(off > self.corridor.bound_m)
        return self.corridor.violation(enu[int(bad[0])]) if bad.size else None

    # ------------------------------------------------------------------------------------ run
    def run(self) -> AutoFlightReport:
        """Prepare, upload, fly; the report, or MissionAborted (exit 7) / FlightError."""
        if self.plan is None:
            self.prepare()
        assert self.path is not None and self.plan is not None
        self._stage(f"flight path: {self.path.lead_in}, then {len(self.waypoints) - 1} planned legs; "
                    f"{len(self.plan.mission)} mission items")
        self.upload()
        try:
            mission = fly_mission(self.backend, self.plan, time_scale=self.options.time_scale,
                                  timeout_s=self.options.timeout_s, link_timeout_s=self.options.link_timeout_s,
                                  command_timeout_s=self.options.command_timeout_s,
                                  hold_timeout_s=self.options.hold_timeout_s, watch=self._watch,
                                  on_armed=self._on_armed,
                                  on_progress=lambda done, total: self._stage(f"mission item {done}/{total} passed"))
        except MissionAborted as exc:
            exc.auto_report = self.report(exc.report)  # type: ignore[attr-defined]
            raise
        return self.report(mission)

    def report(self, mission: MissionFlightReport) -> AutoFlightReport:
        """The report of a (possibly aborted) flight."""
        assert self.frame is not None and self.path is not None and self.plan is not None
        ned = mission.track_ned
        enu = self.frame.ned_to_enu(ned) if len(ned) else np.zeros((0, 3))
        walls = np.array([p.wall_s for p in mission.positions])
        to_goal = enu[walls <= mission.goal_reached_wall_s] if len(enu) else enu
        dev = polyline_distance(to_goal, self.path.points) if len(to_goal) else np.zeros(0)
        clearance = float(self.world.clearance(enu).min()) if len(enu) else math.nan
        inside = int(self.world.inside_inflated(enu).sum()) if len(enu) else 0
        goal = mission.goal_reached_wall_s
        stamps = [p.vehicle_s for p in mission.positions if p.vehicle_s is not None]
        # the vehicle's own clock where its positions carry it (a SITL's speed-up need not be exact)
        duration = stamps[-1] - stamps[0] if len(stamps) > 1 and stamps[-1] > stamps[0] else mission.vehicle_s
        return AutoFlightReport(
            autopilot=self.backend.autopilot, outcome=mission.outcome, items_passed=len(mission.reached),
            items_total=len(mission.expected), duration_s=duration, wall_s=mission.wall_s,
            time_scale=self.options.time_scale,
            max_deviation_m=float(dev.max()) if len(dev) else math.nan,
            rms_deviation_m=float(np.sqrt(np.mean(dev ** 2))) if len(dev) else math.nan,
            deviation_samples=len(dev), corridor_m=self.options.corridor_m, min_clearance_m=clearance,
            planned_min_clearance_m=self.planned_min_clearance_m, track_points_in_obstacles=inside,
            safety_margin_m=self.spec.safety_margin_m, landed=mission.landed, final_mode=mission.final_mode,
            hold_confirmed=mission.hold_confirmed, frame=self.frame.describe(), lead_in=self.path.lead_in,
            compiled=dict(self.plan.metadata), started_wall_s=mission.started_wall_s,
            goal_wall_s=goal if math.isfinite(goal) else None, ended_wall_s=mission.ended_wall_s,
            flown_enu=enu, path_enu=self.path.points)
