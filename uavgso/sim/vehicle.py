"""A simulated multicopter inside the fake autopilot: modes, arming, takeoff, offboard setpoints, missions.

It plugs into :class:`~uavgso.sim.fake_autopilot.FakeAutopilot` through its extension points only
(``add_handler``, ``add_command``, ``add_periodic``) and runs on the fake's thread. This module wires the
parts and keeps the clock and the records; each job has its module: :mod:`~uavgso.sim.mode_logic` (modes,
arming, takeoff, RTL), :mod:`~uavgso.sim.auto_mission` (the mission in AUTO), :mod:`~uavgso.sim.dynamics`
(motion and guidance), :mod:`~uavgso.sim.params` (the parameter table), :mod:`~uavgso.sim.telemetry` (what
it reports, and its local frame). What it models:

* **Modes** as PX4 (custom main/sub modes: OFFBOARD, AUTO.MISSION, AUTO.LOITER, AUTO.TAKEOFF, AUTO.RTL,
  AUTO.LAND, POSCTL, ...) or ArduPilot Copter (GUIDED, AUTO, LOITER, BRAKE, RTL, LAND, STABILIZE, ...),
  changed by MAV_CMD_DO_SET_MODE and reported in HEARTBEAT (base_mode custom + armed flags, custom_mode;
  an extra HEARTBEAT goes out at each change). PX4 refuses OFFBOARD while armed without a setpoint in
  the last ``COM_OF_LOSS_T``; ArduPilot refuses arming in AUTO, RTL, LAND and BRAKE.
* **Arming** (MAV_CMD_COMPONENT_ARM_DISARM; home is set where the vehicle arms) and **takeoff**
  (MAV_CMD_NAV_TAKEOFF: PX4 reads param7 as AMSL altitude, NaN = parameter MIS_TAKEOFF_ALT, and goes
  AUTO.TAKEOFF then AUTO.LOITER; ArduPilot needs GUIDED, reads param7 as altitude above home, and stays
  GUIDED). MAV_CMD_MISSION_START, NAV_RETURN_TO_LAUNCH and NAV_LAND switch modes.
* **Dynamics** (:mod:`uavgso.sim.dynamics`): a point mass under a cascaded position controller
  (feed-forward velocity and acceleration plus P on position, then P on velocity) with speed,
  acceleration and jerk limits, a response lag and a setpoint delay, and an estimator whose drift makes
  the *reported* position wander from the truth. How much of each is a profile (:mod:`uavgso.sim.config`):
  ``SimConfig()`` / ``SimConfig.profile("ideal")`` tracks within centimetres (for tests of the protocol),
  ``"px4-sih"`` and ``"ardupilot-sitl"`` behave like those SITL autopilots (``docs/simulated-vehicle.md``).
  The autopilot's logic (controller, modes, telemetry) works on the estimate, the physics on the truth:
  :attr:`SimVehicle.position_ned` is the estimate (what LOCAL_POSITION_NED reports),
  :attr:`SimVehicle.true_position_ned` the truth. SET_POSITION_TARGET_LOCAL_NED (frame LOCAL_NED) honours
  its ``type_mask``.
* **Offboard loss**: PX4 drops from OFFBOARD into Hold (AUTO.LOITER) when setpoints stop for more than
  ``COM_OF_LOSS_T`` (1 s), with a STATUSTEXT. (Real PX4's default action is Position mode, which holds
  too.) ArduPilot GUIDED keeps its last position target, and drops velocity/acceleration targets after 3 s.
* **Missions** in AUTO: NAV_TAKEOFF, NAV_WAYPOINT (acceptance radius = param2, or NAV_ACC_RAD when 0;
  hold time = param1), DO_CHANGE_SPEED, NAV_LOITER_*, NAV_LAND, NAV_RETURN_TO_LAUNCH, with
  MISSION_CURRENT and MISSION_ITEM_REACHED. PX4 starts on arming in AUTO.MISSION; ArduPilot, landed in
  AUTO, waits for MISSION_START. RTL climbs to ``rtl_alt_m``, returns above home, lands and disarms.
* **Telemetry**: LOCAL_POSITION_NED and GLOBAL_POSITION_INT at ``telemetry_hz`` (wall), GPS_GLOBAL_ORIGIN
  at 1 Hz and on MAV_CMD_REQUEST_MESSAGE, a small parameter table (PARAM_SET / PARAM_REQUEST_READ).

**Speed-up.** With ``speedup = k`` the vehicle's clock runs k times faster than the wall clock
(``VehicleState.time_scale``): physics, timeouts, hold times and ``time_boot_ms`` all use vehicle time.
Link-level timing (heartbeat, telemetry and mission-protocol timers) stays in wall time. A GCS must
therefore follow the vehicle's time: :mod:`uavgso.offboard` takes ``time_scale = k`` and sends at
``rate_hz * k`` wall Hz, so that the vehicle sees ``rate_hz``.

For tests it records every setpoint it accepted (:attr:`SimVehicle.setpoints`), every command
(:attr:`SimVehicle.commands`) and every mode change (:attr:`SimVehicle.modes`), with vehicle and wall times.
"""

from __future__ import annotations

import logging
import math
import time
from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..autopilot import mavlink as c
from ..autopilot.params import DEFAULTS, cruise_speed_m_s
from ..geo import enu_to_geodetic
from ..link.endpoint import Message
from ..mission.items import GeoPoint
from .auto_mission import MissionRunner
from .config import PROFILES, SimConfig
from .dynamics import DelayLine, Multicopter, Target, Vec, goto, turn_yaw
from .fake_autopilot import FakeAutopilot
from .mode_logic import FlightModes
from .params import ParamServer
from .telemetry import OriginFrame, Telemetry

log = logging.getLogger(__name__)

__all__ = ["PROFILES", "CommandRecord", "ModeChange", "ReceivedSetpoint", "SimConfig", "SimVehicle",
           "make_sim_autopilot", "spawn_below_start"]

_MAX_CATCH_UP_S = 0.5  # vehicle seconds integrated per physics call at most (after a stall)
_SUBSTEP_S = 0.01


@dataclass(frozen=True, slots=True)
class ReceivedSetpoint:
    """One SET_POSITION_TARGET_LOCAL_NED as the vehicle took it."""

    vehicle_s: float
    wall_s: float
    frame: int
    type_mask: int
    position: Vec
    velocity: Vec
    acceleration: Vec
    yaw_rad: float


@dataclass(frozen=True, slots=True)
class CommandRecord:
    vehicle_s: float
    wall_s: float
    command: int
    params: tuple[float, ...]
    result: int


@dataclass(frozen=True, slots=True)
class ModeChange:
    vehicle_s: float
    wall_s: float
    mode: str
    reason: str


class SimVehicle:
    """The simulation attached to one FakeAutopilot (construct before ``fake.start()``)."""

    def __init__(self, fake: FakeAutopilot, config: SimConfig = SimConfig(),
                 rng: np.random.Generator | None = None) -> None:
        self.fake = fake
        self.config = config
        self.state = fake.state
        self.autopilot = fake.state.autopilot
        self.state.time_scale = config.speedup
        self.state.boot_monotonic_s = time.monotonic()
        self.origin = config.origin or self.state.home
        spawn = config.spawn or self.state.home
        self.state.home = GeoPoint(spawn.lat_deg, spawn.lon_deg, spawn.alt_m)
        self.frame = OriginFrame(self.origin)
        self.ground_down_m = self.origin.alt_m - spawn.alt_m
        start = self.geodetic_to_ned(spawn.lat_deg, spawn.lon_deg, spawn.alt_m)
        self.set_home_local(start)
        self.rng = rng if rng is not None else np.random.default_rng(config.seed)
        self.physics = Multicopter(config, (start[0], start[1], self.ground_down_m), self.ground_down_m, self.rng)
        self.params: dict[str, float] = dict(DEFAULTS[self.autopilot])
        self.params.update(config.params)
        self.setpoints: deque[ReceivedSetpoint] = deque(maxlen=200_000)
        self.commands: list[CommandRecord] = []
        self.statustexts: list[str] = []
        self.latest_setpoint: ReceivedSetpoint | None = None
        self._delayed: DelayLine[ReceivedSetpoint] = DelayLine(config.setpoint_delay_s)  # the one acting
        self.logic = FlightModes(self)
        self.modes: list[ModeChange] = [ModeChange(0.0, time.monotonic(), self.logic.mode, "boot")]
        self.mission = MissionRunner(self, cruise_speed_m_s(self.autopilot, self.params, config.cruise_speed_m_s))
        self.telemetry = Telemetry(fake.send, self.state, config, self.physics, self.frame, self._physics_tick)
        self._last_s = 0.0
        self.logic.apply_to_state()
        self._attach()

    # ------------------------------------------------------------------------------------ wiring
    def _attach(self) -> None:
        fake, logic = self.fake, self.logic
        fake.add_handler("SET_POSITION_TARGET_LOCAL_NED", self._on_setpoint)
        for name, handler in ParamServer(self.params, fake.send).handlers().items():
            fake.add_handler(name, handler)
        for command, handler in ((c.MAV_CMD_COMPONENT_ARM_DISARM, logic.cmd_arm),
                                 (c.MAV_CMD_NAV_TAKEOFF, logic.cmd_takeoff),
                                 (c.MAV_CMD_DO_SET_MODE, logic.cmd_set_mode),
                                 (c.MAV_CMD_MISSION_START, logic.cmd_mission_start),
                                 (c.MAV_CMD_NAV_RETURN_TO_LAUNCH, logic.cmd_rtl),
                                 (c.MAV_CMD_NAV_LAND, logic.cmd_land),
                                 (c.MAV_CMD_SET_MESSAGE_INTERVAL, lambda _msg: c.MAV_RESULT_ACCEPTED)):
            fake.add_command(command, self._recorded(handler))
        fallback = fake.add_command(c.MAV_CMD_REQUEST_MESSAGE, self._recorded(self._cmd_request_message))
        self._request_fallback = fallback
        fake.add_periodic(1.0 / self.config.physics_hz, self._physics_tick)
        fake.add_periodic(1.0 / self.config.telemetry_hz, self.telemetry.send_position)
        if self.config.global_origin:
            fake.add_periodic(1.0, self.telemetry.send_origin)

    def _recorded(self, handler: Any) -> Any:
        def run(msg: Message) -> int:
            result = int(handler(msg))
            self.commands.append(CommandRecord(self.now_s(), time.monotonic(), int(msg.command),
                                               tuple(float(getattr(msg, f"param{i}")) for i in range(1, 8)), result))
            return result
        return run

    def _cmd_request_message(self, msg: Message) -> int:
        return self.telemetry.on_request_message(msg, self._request_fallback)

    # ------------------------------------------------------------------------------------ frames and clock
    def now_s(self) -> float:
        """Vehicle seconds since boot."""
        return self.state.time_boot_s()

    def geodetic_to_ned(self, lat_deg: float, lon_deg: float, alt_amsl_m: float) -> Vec:
        return self.frame.to_ned(lat_deg, lon_deg, alt_amsl_m)

    def ned_to_geodetic(self, ned: Vec) -> tuple[float, float, float]:
        return self.frame.to_geodetic(ned)

    def set_home_local(self, ned: Vec) -> None:
        # PX4 reports home's local position in HOME_POSITION x, y, z; ArduPilot sends zeros there.
        if self.autopilot == "px4":
            self.state.home_local_ned = (float(ned[0]), float(ned[1]), float(ned[2]))

    @property
    def position_ned(self) -> Vec:
        """Where the vehicle thinks it is: what it reports (LOCAL_POSITION_NED) and what its controller holds."""
        return self.physics.est_position

    @property
    def velocity_ned(self) -> Vec:
        """The vehicle's velocity estimate (what it reports)."""
        return self.physics.est_velocity

    @property
    def true_position_ned(self) -> Vec:
        """Where it really is (differs from :attr:`position_ned` by the estimator's drift)."""
        return self.physics.position

    @property
    def true_velocity_ned(self) -> Vec:
        return self.physics.velocity

    @property
    def landed(self) -> bool:
        return self.physics.landed

    # ------------------------------------------------------------------------------------ modes
    @property
    def mode(self) -> str:
        return self.logic.mode

    @property
    def armed(self) -> bool:
        return self.logic.armed

    def set_mode(self, name: str, reason: str) -> None:
        """Enter a mode (by its name) and set up what it flies."""
        self.logic.set(name, reason)

    def mode_change(self, name: str, reason: str) -> ModeChange:
        return ModeChange(self.now_s(), time.monotonic(), name, reason)

    def hold_at(self, position: Vec) -> None:
        self.logic.hold = position

    def holding_point(self) -> Vec:
        """Where the vehicle holds when its mode has nothing to fly (the hold point, else here)."""
        return self.logic.hold or self.position_ned

    def goto(self, goal: Vec, segment_start: Vec, speed: float) -> Target:
        """Fly the straight line ``segment_start`` -> ``goal`` at ``speed``, braking to stop at the goal."""
        return goto(self.position_ned, goal, segment_start, speed, self.config.max_accel_m_s2,
                    self.config.position_gain)

    def statustext(self, text: str, severity: int = c.MAV_SEVERITY_INFO) -> None:
        self.statustexts.append(text)
        self.fake.send("statustext", severity=severity, text=text.encode("utf-8")[:50])

    # ------------------------------------------------------------------------------------ setpoints
    def _on_setpoint(self, msg: Message) -> None:
        if msg.target_system not in (0, self.state.system_id) or msg.target_component not in (0, self.state.component_id):
            return
        if int(msg.coordinate_frame) != c.MAV_FRAME_LOCAL_NED:
            log.debug("sim: ignoring a setpoint in frame %d", msg.coordinate_frame)
            return
        self._physics_tick()  # the previous setpoint applies up to this instant
        sp = ReceivedSetpoint(self.now_s(), time.monotonic(), int(msg.coordinate_frame), int(msg.type_mask),
                              (float(msg.x), float(msg.y), float(msg.z)), (float(msg.vx), float(msg.vy), float(msg.vz)),
                              (float(msg.afx), float(msg.afy), float(msg.afz)), float(msg.yaw))
        self.setpoints.append(sp)
        self.latest_setpoint = sp
        self._delayed.push(sp.vehicle_s, sp)

    def acting_setpoint(self, now: float) -> ReceivedSetpoint | None:
        """The setpoint acting at ``now`` (``setpoint_delay_s`` after it arrived)."""
        return self._delayed.at(now)

    def forget_setpoints(self) -> None:
        self.latest_setpoint = None
        self._delayed.clear()

    # ------------------------------------------------------------------------------------ simulation
    def _physics_tick(self) -> None:
        now = self.now_s()
        dt = min(now - self._last_s, _MAX_CATCH_UP_S)
        self._last_s = now
        t = now - dt
        while dt > 1e-9:
            h = min(dt, _SUBSTEP_S)
            t += h
            self._step(t, h)
            dt -= h

    def _step(self, now: float, h: float) -> None:
        target = self.logic.target(now)
        if self.physics.step(now, h, target, self.armed):
            self._turn(h, self.physics.velocity)

    def _turn(self, h: float, velocity: Vec) -> None:
        sp = self.latest_setpoint
        if self.mode == self.logic.role("offboard") and sp is not None:
            if sp.type_mask & c.IGNORE_YAW:
                return
            want = math.degrees(sp.yaw_rad)
        elif math.hypot(velocity[0], velocity[1]) > 0.5:
            want = math.degrees(math.atan2(velocity[1], velocity[0]))
        else:
            return
        self.physics.yaw_deg = turn_yaw(self.physics.yaw_deg, want, self.config.yaw_rate_deg_s, h)


def spawn_below_start(spec: Any) -> GeoPoint:
    """Where a vehicle stands to fly a mission: on the ground (home's altitude) below its start."""
    lat, lon, _ = enu_to_geodetic(np.array([[spec.start[0], spec.start[1], 0.0]]), spec.home)
    return GeoPoint(float(lat[0]), float(lon[0]), float(spec.home.alt_amsl_m))


def make_sim_autopilot(autopilot: str = "px4", config: SimConfig = SimConfig(),
                       **fake_options: Any) -> tuple[FakeAutopilot, SimVehicle]:
    """A FakeAutopilot with a SimVehicle attached (not started): ``with fake: ...`` runs it."""
    fake = FakeAutopilot(autopilot, **fake_options)
    return fake, SimVehicle(fake, config)
