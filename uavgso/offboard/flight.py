"""A planned trajectory flown offboard, start to finish: what ``uavgso fly`` and ``uavgso demo`` run.

1. wait for the vehicle's position; read its origin and home and build the ENU -> local NED mapping
   (:mod:`uavgso.offboard.frames`; without a global origin ``origin="auto"`` falls back to ``"here"`` on
   the ground, and to HOME_POSITION's geodetic and local positions when the vehicle is already armed);
2. with ``arm``: switch to an arm-capable mode (ArduPilot GUIDED, which its takeoff needs; PX4 Hold
   unless already in a mode that can arm), arm, read home again (both autopilots reset it at arming),
   take off to the start's height (at least 1 m) and wait until there; without ``arm`` the vehicle must be
   armed (and normally airborne) already;
3. read the vehicle's motion limits from its parameters (:mod:`uavgso.offboard.limits`) and, where the
   mission asks for more, re-time the trajectory within what both allow;
4. plan a lead-in from where the vehicle is to the trajectory's start: straight (rest to rest) when that
   is free, else around the obstacles with the exact grid planner (refused if longer than
   ``max_lead_in_m``); sample lead-in and trajectory into setpoints and check every setpoint is free;
5. stream them (:class:`~uavgso.offboard.streamer.OffboardStreamer`) with every position checked
   against the safety corridor (:mod:`uavgso.offboard.corridor`: within ``corridor_m`` of the planned
   path, outside the obstacles inflated by the safety margin); the first violation commands hold and
   ends the flight (exit 7). Then build the report.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..errors import FlightError, MissionFileError, PlanningError, UsageError
from ..geometry import World
from ..mission.compiler import MIN_TAKEOFF_ALT_M
from ..spec import MissionSpec
from ..trajectory import Trajectory, plan_trajectory
from .backend import OffboardBackend, PendingCommand, PositionSample, fresh_position
from .accuracy import check_position_accuracy
from .corridor import Corridor
from .frames import LocalFrame, frame_from_here, frame_from_home, frame_from_vehicle
from .limits import VehicleLimits, flight_vehicle, read_limits
from .report import FlightReport, build_report
from .setpoints import SetpointSeries, rest_to_rest, sample_setpoints, series_to_enu
from .streamer import OffboardStreamer, ProgressFn, StreamLog, StreamOptions

log = logging.getLogger(__name__)

ORIGIN_METHODS = ("auto", "global", "here", "identity")
_LEAD_IN_MIN_M = 0.05
_POSITION_SLACK_M = 0.2
_LEAD_IN_ROOM_M = 1.5  # a lead-in planned around obstacles may use this much room around the vehicle
_TAKEOFF_TOLERANCE_M = 0.3  # height (m) and speed (m/s) within which the takeoff counts as settled
_TAKEOFF_TRANSIENT_S = 8.0  # after this long (vehicle time) a steady height near the target will do...
_TAKEOFF_MISS_M = 1.5  # ...if it is within this of the target

StageFn = Callable[[str], None]


@dataclass(frozen=True, slots=True)
class FlightOptions:
    """How to fly: stream timing (see StreamOptions), arming, yaw, acceleration feed-forward, the origin
    mapping, the longest lead-in, the corridor half-width (None: the mission's ``corridor_m``), whether to
    keep within the vehicle's own limits, the time allowed (vehicle seconds) for takeoff and how long the
    vehicle must then hold its height before the flight starts."""

    stream: StreamOptions = StreamOptions()
    arm: bool = False
    yaw: str | float = "path"
    acceleration: bool = True
    origin: str = "auto"
    max_lead_in_m: float = 10.0
    corridor_m: float | None = None
    vehicle_limits: bool = True
    takeoff_timeout_s: float = 60.0
    takeoff_settle_s: float = 2.0
    takeoff_height_m: float | None = None
    trajectory_mode: str | None = None
    geo_timeout_s: float = 3.0
    command_timeout_s: float = 5.0
    check_accuracy: bool = True  # refuse where the vehicle's stated position accuracy exceeds the margin

    def __post_init__(self) -> None:
        if self.origin not in ORIGIN_METHODS:
            raise UsageError(f"origin must be one of {', '.join(ORIGIN_METHODS)}, got {self.origin!r}")
        if self.corridor_m is not None and not (self.corridor_m >= 0 and math.isfinite(self.corridor_m)):
            raise UsageError(f"the corridor must be a finite number of metres >= 0, got {self.corridor_m}")


class OffboardFlight:
    """One flight of ``trajectory`` (plan ENU) through ``backend`` (opened by the caller)."""

    def __init__(self, backend: OffboardBackend, spec: MissionSpec, world: World, trajectory: Trajectory,
                 options: FlightOptions = FlightOptions(), *, on_progress: ProgressFn | None = None,
                 on_stage: StageFn | None = None) -> None:
        self.backend = backend
        self.spec = spec
        self.world = world
        self.trajectory = trajectory
        self.options = options
        self.streamer = OffboardStreamer(backend, options.stream, on_progress=on_progress)
        self._stage = on_stage or (lambda text: log.info("%s", text))
        self.frame: LocalFrame | None = None
        self.phases: list[tuple[str, SetpointSeries]] = []
        self.stream_log: StreamLog | None = None
        self.corridor: Corridor | None = None
        self.limits = VehicleLimits()
        self.vehicle = spec.vehicle  # the mission's limits, lowered to the vehicle's own before streaming
        self._home_amsl_m: float | None = None
        #: After an interrupt: whether the vehicle confirmed the hold it was commanded (None: not armed).
        self.hold_confirmed: bool | None = None

    def abort(self, reason: str) -> None:
        """Stop a running flight safely from another thread (it then raises OffboardAborted)."""
        self.streamer.abort(reason)

    # ------------------------------------------------------------------------------------ steps
    def _wait(self, command: PendingCommand, what: str) -> None:
        if not command.wait(self.options.command_timeout_s):
            raise FlightError(f"could not {what}: {command.error}")

    def _position(self, timeout_s: float) -> np.ndarray:
        return fresh_position(self.backend, timeout_s)

    def _ground_down_m(self, duration_s: float = 1.0) -> float:
        """The vehicle's local D on the ground, averaged over ``duration_s`` (its estimate jitters)."""
        samples: list[float] = []
        deadline = time.monotonic() + duration_s / self.options.stream.time_scale
        while time.monotonic() < deadline or not samples:
            samples.append(float(self._position(self.options.stream.link_timeout_s)[2]))
            time.sleep(0.05)
        return float(np.mean(samples))

    def _frame(self, here_ned: np.ndarray, ground_down_m: float | None = None) -> LocalFrame:
        """The plan's frame on the vehicle. ``ground_down_m``: its local D standing disarmed on the ground
        (None: it may be flying, and the ground is where its home is)."""
        method = self.options.origin
        home = self.spec.home
        if method == "identity":
            return LocalFrame.identity(home)
        start_ground = np.array([self.spec.start[0], self.spec.start[1], 0.0])
        if method == "here" and ground_down_m is not None:
            return frame_from_here(home, start_ground, here_ned)
        geo = self.backend.geo(self.options.geo_timeout_s)
        self._home_amsl_m = geo.home.alt_m if geo.home is not None else None
        if geo.origin is not None and method != "here":
            return frame_from_vehicle(home, geo.origin, geo.home, ground_down_m)
        if method == "global":
            raise FlightError("the vehicle sent no GPS_GLOBAL_ORIGIN (no global position?): "
                              "use --origin here with the vehicle standing at the plan's start")
        if ground_down_m is not None:
            log.warning("the vehicle sent no GPS_GLOBAL_ORIGIN: assuming it stands at the plan's start")
            return frame_from_here(home, start_ground, here_ned)
        # Armed, perhaps flying, with no global origin: its height above the ground is known only from
        # where its home is in its local frame (assuming the vehicle stands on that ground would put the
        # plan as high above it as the vehicle flies).
        if geo.home is None or geo.home_local_ned is None:
            raise FlightError("the vehicle is armed and sent neither GPS_GLOBAL_ORIGIN nor HOME_POSITION, so "
                              "where its ground is is unknown: land it and fly with --arm, or use --origin identity")
        if method == "here" or (geo.home.lat_deg == 0.0 and geo.home.lon_deg == 0.0):
            return frame_from_here(home, start_ground, here_ned, ground_down_m=geo.home_local_ned[2])
        return frame_from_home(home, geo.home, geo.home_local_ned)

    def _takeoff_altitudes(self, frame: LocalFrame, target_m: float) -> tuple[float, float | None]:
        """The takeoff target as the autopilot's command wants it: (metres above the vehicle's home,
        AMSL metres), both aimed at ``target_m`` above the ground of ``frame`` (home and ground differ
        on PX4 SIH by up to a metre)."""
        if frame.origin is None:
            return target_m, self._home_amsl_m + target_m if self._home_amsl_m is not None else None
        amsl = frame.origin.alt_m - frame.home_down_m + target_m  # the estimate's altitude = origin alt - D
        above_home = amsl - self._home_amsl_m if self._home_amsl_m is not None else target_m
        return above_home, amsl

    def _takeoff_height(self, launch_enu: np.ndarray) -> float:
        """How high to climb where the vehicle stands: the start's height (or ``--takeoff-m``) if the column
        above it is clear of the obstacles inflated by the planning margin, else the lowest takeoff (the
        lead-in then goes around); FlightError if even that is not clear."""
        asked = self.options.takeoff_height_m or max(float(self.spec.start[2]), MIN_TAKEOFF_ALT_M)
        ground = np.array([launch_enu[0], launch_enu[1], 0.0])
        world = _stretched(self.world, ground)
        where = np.round(ground[:2], 2).tolist()
        if not world.points_free(ground[None, :])[0]:
            raise FlightError(f"the vehicle stands at {where}, inside an obstacle inflated by the planning margin "
                              f"({self.world.margin:g} m): it cannot take off there safely")
        for height in (asked, MIN_TAKEOFF_ALT_M):
            top = np.array([ground[0], ground[1], height])
            if world.segments_free(ground[None, :], top[None, :])[0]:
                return height
        raise FlightError(f"the vehicle at {where} cannot climb to {MIN_TAKEOFF_ALT_M:g} m there: the column above "
                          "it is not clear of the inflated obstacles")

    def _arm_and_take_off(self, here_ned: np.ndarray) -> LocalFrame:
        backend = self.backend
        status = backend.status()
        target = math.nan
        if status.armed:
            frame = self._frame(here_ned)
        else:
            frame = self._frame(here_ned, self._ground_down_m())  # disarmed: on the ground, plan z = 0 there
            target = self._takeoff_height(frame.ned_to_enu(here_ned)[0])  # before arming: refuse a blocked climb
            prepare = backend.prepare_to_arm(status.mode)
            if prepare is not None:
                self._wait(prepare, "switch to a mode that can arm and take off")
            self._wait(backend.arm(), "arm")
            self._stage("armed")
        height = float(frame.ned_to_enu(here_ned)[0, 2])
        if height > 0.3:
            self._stage(f"already airborne at {height:.1f} m: no takeoff")
            return frame
        if math.isnan(target):  # armed on the ground
            target = self._takeoff_height(frame.ned_to_enu(here_ned)[0])
        if not status.armed:  # we armed it, after _frame read home: home moves at arming
            home = backend.geo(self.options.geo_timeout_s).home
            self._home_amsl_m = home.alt_m if home is not None else None
        above_home, amsl = self._takeoff_altitudes(frame, target)
        self._wait(backend.takeoff(above_home, amsl), f"take off to {target:.1f} m")
        z = self._settle_after_takeoff(frame, target)
        self._stage(f"took off to {target:.1f} m (steady at {z:.2f} m)")
        return frame

    def _settle_after_takeoff(self, frame: LocalFrame, target: float) -> float:
        """Wait until the height has stayed put for ``takeoff_settle_s``; returns it.

        A real vehicle's height estimate jumps right after liftoff (PX4 SIH: 1.5 m, back within ~8 s), so
        only a height that stays put counts. Within the first ``_TAKEOFF_TRANSIENT_S`` it must also be the
        target; after that any steady height off the ground within ``_TAKEOFF_MISS_M`` of it will do (an
        autopilot that aims at its home, which can sit a metre off the ground it stood on: the lead-in then
        flies from there).
        """
        opts, scale = self.options, self.options.stream.time_scale
        started = time.monotonic()
        deadline = started + opts.takeoff_timeout_s / scale
        since: float | None = None
        reference = math.nan
        here = self.backend.status().position
        launch = frame.ned_to_enu(here.position_ned_m)[0] if here is not None else np.zeros(3)
        safe_world = _stretched(World.from_spec(self.spec, margin=self.spec.safety_margin_m), launch)
        while True:
            status = self.backend.status()
            if status.position is not None:
                enu = frame.ned_to_enu(status.position.position_ned_m)
                if safe_world.inside_inflated(enu)[0]:
                    self._hold_now()
                    raise FlightError(f"the vehicle entered an obstacle inflated by the {safe_world.margin:g} m "
                                      f"safety margin during takeoff, at {np.round(enu[0], 2).tolist()}; "
                                      "it was commanded to hold")
                z = float(enu[0, 2])
                speed = float(np.linalg.norm(status.position.velocity_ned_m_s))
                late = (time.monotonic() - started) * scale >= _TAKEOFF_TRANSIENT_S
                aim = reference if since is not None else z
                steady = abs(z - aim) < _TAKEOFF_TOLERANCE_M and speed < _TAKEOFF_TOLERANCE_M
                on_target = abs(z - target) < _TAKEOFF_TOLERANCE_M or (
                    late and abs(z - target) < _TAKEOFF_MISS_M and z > 0.5 * target)
                if steady and on_target:
                    if since is None:
                        since, reference = time.monotonic(), z
                    elif (time.monotonic() - since) * scale >= opts.takeoff_settle_s:
                        return z
                else:
                    since = None
            if time.monotonic() > deadline:
                raise FlightError(f"the vehicle did not reach the takeoff height {target:.1f} m within "
                                  f"{opts.takeoff_timeout_s:g} s")
            time.sleep(0.01)

    def _hold_now(self) -> None:
        """Ctrl-C before streaming (e.g. during takeoff): command hold, briefly waiting for the answer."""
        if self.backend.status().armed:
            self.hold_confirmed = False
            try:
                self.hold_confirmed = self.backend.hold(urgent=True).wait(1.0)
            except Exception as exc:  # noqa: BLE001 - best effort on the way out
                log.warning("could not command hold: %s", exc)

    def _lead_in(self, here_enu: np.ndarray, start: np.ndarray) -> Trajectory | None:
        """From where the vehicle is to the plan's start: straight when free, else planned around the obstacles."""
        distance = float(np.linalg.norm(start - here_enu))
        if distance <= _LEAD_IN_MIN_M:
            return None
        opts = self.options
        if distance > opts.max_lead_in_m:
            raise FlightError(f"the vehicle is {distance:.1f} m from the plan's start (more than the "
                              f"{opts.max_lead_in_m:g} m lead-in allowed): bring it closer first")
        # The vehicle's own position is measured, not planned: the map's bounds stretch to take it in (a
        # start on a bounds face), its obstacles never.
        world = _stretched(self.world, here_enu)
        if not world.points_free(here_enu[None, :])[0]:
            raise FlightError(f"the vehicle ({np.round(here_enu, 2).tolist()}) is inside an obstacle inflated "
                              f"by the plan's {self.world.margin:g} m margin: move it clear first")
        vehicle = self.vehicle
        if world.segments_free(here_enu[None, :], start[None, :])[0]:
            return rest_to_rest(here_enu, start, vehicle.cruise_speed_m_s, vehicle.max_accel_m_s2)
        from ..pipeline import run_pipeline

        around = _stretched(self.world, here_enu, _LEAD_IN_ROOM_M)  # room to go around an obstacle's end
        lo, hi = around.bounds_lo, around.bounds_hi
        spec = self.spec.model_copy(update={"start": tuple(here_enu.tolist()), "goal": tuple(start.tolist()),
                                            "bounds": self.spec.bounds.model_copy(update={"min": tuple(lo.tolist()),
                                                                                          "max": tuple(hi.tolist())})})
        try:
            planned = run_pipeline(spec, "optimal")
            # the same kind of trajectory as the flight's (rest-to-rest legs by default), at the vehicle's limits
            lead = plan_trajectory(planned.waypoints, planned.problem.world, self.vehicle, mode=self.trajectory.mode)
        except (PlanningError, MissionFileError) as exc:
            raise FlightError(f"no lead-in from the vehicle ({np.round(here_enu, 2).tolist()}) to the plan's start: "
                              f"{exc}") from None
        length = float(np.sum(np.linalg.norm(np.diff(lead.waypoints, axis=0), axis=1)))
        if length > opts.max_lead_in_m:
            raise FlightError(f"the lead-in around the obstacles to the plan's start is {length:.1f} m (more than "
                              f"the {opts.max_lead_in_m:g} m allowed): bring the vehicle closer first")
        self._stage(f"lead-in planned around the obstacles: {length:.1f} m")
        return lead

    def _series(self, frame: LocalFrame, here_ned: np.ndarray) -> list[tuple[str, SetpointSeries]]:
        opts = self.options
        rate = opts.stream.rate_hz
        main = sample_setpoints(self.trajectory, frame, rate, yaw=opts.yaw, acceleration=opts.acceleration)
        here_enu = frame.ned_to_enu(here_ned)[0]
        phases: list[tuple[str, SetpointSeries]] = []
        lead = self._lead_in(here_enu, self.trajectory.evaluate(0.0)[0])
        if lead is not None:
            phases.append(("lead-in", sample_setpoints(lead, frame, rate, yaw=float(main.yaw_deg[0]),
                                                       acceleration=opts.acceleration)))
        phases.append(("trajectory", main))
        lenient = _stretched(self.world, here_enu, _LEAD_IN_ROOM_M)
        for name, series in phases:
            enu, _ = series_to_enu(series, frame)
            bad = np.flatnonzero(~(lenient if name == "lead-in" else self.world).points_free(enu))
            if bad.size:
                raise FlightError(f"{name} setpoint {int(bad[0])} at {np.round(enu[bad[0]], 3).tolist()} is not in "
                                  "free space: refusing to fly")
        return phases

    def _corridor(self, frame: LocalFrame, here_ned: np.ndarray) -> Corridor:
        """The planned path (from where the vehicle is, lead-in included), the bound and the safety-margin world."""
        path = [frame.ned_to_enu(here_ned)] + [series_to_enu(series, frame)[0] for _, series in self.phases]
        bound = self.options.corridor_m if self.options.corridor_m is not None else self.spec.corridor_m
        return Corridor(np.vstack(path), bound, World.from_spec(self.spec, margin=self.spec.safety_margin_m))

    def _monitor(self, frame: LocalFrame, corridor: Corridor):  # noqa: ANN202 - a MonitorFn
        def check(sample: PositionSample) -> str | None:
            return corridor.violation(frame.ned_to_enu(sample.position_ned_m)[0])
        return check

    def _apply_vehicle_limits(self) -> None:
        """Re-time the trajectory if the mission asks for more than the vehicle's parameters allow (or for
        another trajectory mode)."""
        mode = self.options.trajectory_mode or self.trajectory.mode
        capped = vehicle = self.spec.vehicle
        if self.options.vehicle_limits:
            self.limits = read_limits(self.backend.autopilot, self.backend.read_params)
            capped = flight_vehicle(vehicle, self.limits)
            self._stage(f"vehicle limits: {self.limits.describe()}")
        if capped == vehicle and mode == self.trajectory.mode:
            return
        self.vehicle = capped
        self._stage(f"trajectory ({mode}) re-timed: speed {capped.max_speed_m_s:g} m/s (cruise "
                    f"{capped.cruise_speed_m_s:g}), acceleration {capped.max_accel_m_s2:g} m/s^2")
        self.trajectory = plan_trajectory(self.trajectory.waypoints, self.world, capped, mode=mode)

    # ------------------------------------------------------------------------------------ run
    def run(self) -> FlightReport:
        """Fly; returns the report, or raises FlightError (OffboardAborted carries the partial log)."""
        try:
            self._prepare()
        except KeyboardInterrupt:
            self._hold_now()
            raise
        try:
            self.stream_log = self.streamer.fly(self.phases)
        except KeyboardInterrupt:
            self.hold_confirmed = self.streamer.log.hold_confirmed if self.streamer.log is not None else None
            raise
        return self.report(self.stream_log)

    def _prepare(self) -> None:
        """Everything before the stream: the vehicle's limits (the trajectory re-timed to them), the frame
        (after arming and takeoff, with ``arm``), the setpoint phases, the corridor and its monitor."""
        here = self._position(max(self.options.geo_timeout_s, self.options.stream.link_timeout_s))
        if self.options.check_accuracy:
            self._stage(check_position_accuracy(self.backend, self.spec.safety_margin_m))
        # before the take-off: re-timing takes seconds (smooth), in which a hovering vehicle would wander
        # from the position the lead-in starts at
        self._apply_vehicle_limits()
        if self.options.arm:
            frame = self._arm_and_take_off(here)
            here = self._position(self.options.stream.link_timeout_s)
        else:
            if not self.backend.status().armed:
                raise FlightError("the vehicle is not armed: arm it and take off first, or pass --arm")
            frame = self._frame(here)
        self.frame = frame
        self._stage(f"frame: {frame.describe()}")
        self.phases = self._series(frame, here)
        self.corridor = self._corridor(frame, here)
        self.streamer.monitor = self._monitor(frame, self.corridor)
        self._stage(f"corridor: {self.corridor.bound_m:g} m around the planned path, obstacles inflated by "
                    f"{self.spec.safety_margin_m:g} m")
        total = sum(s.duration_s for _, s in self.phases)
        self._stage(f"streaming {sum(len(s) for _, s in self.phases)} setpoints ({total:.1f} s) at "
                    f"{self.options.stream.rate_hz:g} Hz through {self.backend.name}")

    def report(self, stream_log) -> FlightReport:  # noqa: ANN001 - StreamLog, partial logs included
        """The report of a (possibly aborted) flight of this plan."""
        assert self.frame is not None and self.corridor is not None
        planned = self.trajectory.report.min_clearance_m if self.trajectory.report is not None else None
        return build_report(stream_log, self.frame, self.corridor,
                            acceptance_radius_m=self.options.stream.acceptance_radius_m,
                            planned_min_clearance_m=planned)


def stream_options(rate_hz: float = 20.0, time_scale: float = 1.0, *, acceptance_radius_m: float = 0.5,
                   link_timeout_s: float = 1.5, **more: float) -> StreamOptions:
    """StreamOptions with the usual knobs named (a small convenience for the CLI and tests)."""
    if not math.isfinite(rate_hz) or rate_hz < 2.0:
        raise UsageError(f"--rate-hz must be at least 2 (PX4 needs more than 2 Hz), got {rate_hz:g}")
    return StreamOptions(rate_hz=rate_hz, time_scale=time_scale, acceptance_radius_m=acceptance_radius_m,
                         link_timeout_s=link_timeout_s, **more)


def _stretched(world: World, point_enu: np.ndarray, slack_m: float = _POSITION_SLACK_M) -> World:
    """``world`` with its bounds grown to take in ``point_enu`` and ``slack_m`` around it."""
    lo = np.minimum(world.bounds_lo, point_enu - slack_m)
    hi = np.maximum(world.bounds_hi, point_enu + slack_m)
    return dataclasses.replace(world, bounds_lo=lo, bounds_hi=hi)
