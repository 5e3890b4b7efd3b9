"""A simulated multicopter inside the fake autopilot: modes, arming, takeoff, offboard setpoints, missions.

It plugs into :class:`~uavgso.sim.fake_autopilot.FakeAutopilot` through its extension points only
(``add_handler``, ``add_command``, ``add_periodic``) and runs on the fake's thread. What it models:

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

from ..geo import enu_to_geodetic, geodetic_to_enu
from ..mission.items import GeoPoint, MavCmd, MissionItem, MissionType
from ..autopilot import modes as m
from ..spec import Home
from ..link import constants as c
from ..link.endpoint import Message
from .fake_autopilot import FakeAutopilot
from .config import PROFILES, SimConfig
from .dynamics import DelayLine, Multicopter
from .dynamics import Target as _Target
from .dynamics import add as _add
from .dynamics import clip as _clip
from .dynamics import norm as _norm
from .dynamics import sub as _sub

__all__ = ["PROFILES", "CommandRecord", "ModeChange", "ReceivedSetpoint", "SimConfig", "SimVehicle",
           "make_sim_autopilot", "spawn_below_start"]

log = logging.getLogger(__name__)

Vec = tuple[float, float, float]

MAV_CMD_NAV_RETURN_TO_LAUNCH = 20
MAV_CMD_NAV_LAND = 21
MAV_CMD_NAV_TAKEOFF = 22
MAV_CMD_DO_SET_MODE = 176
MAV_CMD_MISSION_START = 300
MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_CMD_SET_MESSAGE_INTERVAL = 511
MAV_RESULT_TEMPORARILY_REJECTED = 1
MAV_RESULT_FAILED = 4
MAVLINK_MSG_ID_LOCAL_POSITION_NED = 32
MAVLINK_MSG_ID_GLOBAL_POSITION_INT = 33
MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN = 49
MAVLINK_MSG_ID_ESTIMATOR_STATUS = 230
MAV_FRAME_LOCAL_NED = 1
FORCE_DISARM_MAGIC = 21196
MAV_PARAM_TYPE_REAL32 = 9

# type_mask bits of SET_POSITION_TARGET_LOCAL_NED (a set bit means "ignore")
IGNORE_POSITION = 0b111
IGNORE_VELOCITY = 0b111 << 3
IGNORE_ACCELERATION = 0b111 << 6
IGNORE_YAW = 1 << 10
IGNORE_YAW_RATE = 1 << 11

_MAX_CATCH_UP_S = 0.5  # vehicle seconds integrated per physics call at most (after a stall)
_SUBSTEP_S = 0.01
_PARAMS = {"px4": {"MIS_TAKEOFF_ALT": 2.5, "COM_OF_LOSS_T": 1.0, "NAV_ACC_RAD": 2.0, "MPC_XY_CRUISE": 5.0},
           "ardupilot": {"WPNAV_SPEED": 500.0, "WPNAV_RADIUS": 200.0, "RTL_ALT": 1000.0, "PILOT_TKOFF_ALT": 0.0}}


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


@dataclass(slots=True)
class _Mission:
    """Progress through the stored mission in AUTO."""

    started: bool = False
    segment_start: Vec | None = None
    arrived_s: float | None = None  # when the current waypoint was reached (for its hold time)
    speed_m_s: float = 5.0


@dataclass(frozen=True, slots=True)
class _Estimate:
    """The vehicle's own idea of its state (what the mode logic works with)."""

    position: Vec
    velocity: Vec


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
        self._origin_home = Home(lat_deg=self.origin.lat_deg, lon_deg=self.origin.lon_deg,
                                 alt_amsl_m=self.origin.alt_m)
        self.ground_down_m = self.origin.alt_m - spawn.alt_m
        start = self.geodetic_to_ned(spawn.lat_deg, spawn.lon_deg, spawn.alt_m)
        self._set_home_local(start)
        self.rng = rng if rng is not None else np.random.default_rng(config.seed)
        self.physics = Multicopter(config, (start[0], start[1], self.ground_down_m), self.ground_down_m, self.rng)
        self.params: dict[str, float] = dict(_PARAMS[self.autopilot])
        self.params.update(config.params)
        self.armed = False
        self.mode = "AUTO.LOITER" if self.autopilot == "px4" else "STABILIZE"
        self.setpoints: deque[ReceivedSetpoint] = deque(maxlen=200_000)
        self.commands: list[CommandRecord] = []
        self.modes: list[ModeChange] = [ModeChange(0.0, time.monotonic(), self.mode, "boot")]
        self.statustexts: list[str] = []
        self._setpoint: ReceivedSetpoint | None = None  # the latest received
        self._delayed: DelayLine[ReceivedSetpoint] = DelayLine(config.setpoint_delay_s)  # the one acting
        self._hold: Vec | None = None
        self._climb_to: Vec | None = None  # takeoff target
        self._rtl_phase = ""
        self._mission = _Mission(speed_m_s=self._default_cruise())
        self._last_s = 0.0
        self._apply_mode_to_state()
        self._attach()

    # ------------------------------------------------------------------------------------ wiring
    def _attach(self) -> None:
        fake = self.fake
        fake.add_handler("SET_POSITION_TARGET_LOCAL_NED", self._on_setpoint)
        fake.add_handler("PARAM_SET", self._on_param_set)
        fake.add_handler("PARAM_REQUEST_READ", self._on_param_read)
        fake.add_handler("PARAM_REQUEST_LIST", self._on_param_list)
        for command, handler in ((MAV_CMD_COMPONENT_ARM_DISARM, self._cmd_arm),
                                 (MAV_CMD_NAV_TAKEOFF, self._cmd_takeoff),
                                 (MAV_CMD_DO_SET_MODE, self._cmd_set_mode),
                                 (MAV_CMD_MISSION_START, self._cmd_mission_start),
                                 (MAV_CMD_NAV_RETURN_TO_LAUNCH, self._cmd_rtl), (MAV_CMD_NAV_LAND, self._cmd_land),
                                 (MAV_CMD_SET_MESSAGE_INTERVAL, lambda _msg: c.MAV_RESULT_ACCEPTED)):
            fake.add_command(command, self._recorded(handler))
        self._request_fallback = fake.add_command(c.MAV_CMD_REQUEST_MESSAGE, self._recorded(self._cmd_request_message))
        fake.add_periodic(1.0 / self.config.physics_hz, self._physics_tick)
        fake.add_periodic(1.0 / self.config.telemetry_hz, self._send_position)
        if self.config.global_origin:
            fake.add_periodic(1.0, self._send_origin)

    def _recorded(self, handler: Any) -> Any:
        def run(msg: Message) -> int:
            result = int(handler(msg))
            self.commands.append(CommandRecord(self.now_s(), time.monotonic(), int(msg.command),
                                               tuple(float(getattr(msg, f"param{i}")) for i in range(1, 8)), result))
            return result
        return run

    # ------------------------------------------------------------------------------------ frames and clock
    def now_s(self) -> float:
        """Vehicle seconds since boot."""
        return self.state.time_boot_s()

    def geodetic_to_ned(self, lat_deg: float, lon_deg: float, alt_amsl_m: float) -> Vec:
        enu = geodetic_to_enu(lat_deg, lon_deg, alt_amsl_m - self.origin.alt_m, self._origin_home)[0]
        return (float(enu[1]), float(enu[0]), float(-enu[2]))

    def ned_to_geodetic(self, ned: Vec) -> tuple[float, float, float]:
        lat, lon, alt = enu_to_geodetic(np.array([[ned[1], ned[0], -ned[2]]]), self._origin_home)
        return float(lat[0]), float(lon[0]), float(alt[0]) + self.origin.alt_m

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

    def _estimate(self) -> "_Estimate":
        return _Estimate(self.physics.est_position, self.physics.est_velocity)

    # ------------------------------------------------------------------------------------ modes
    def _default_cruise(self) -> float:
        if self.autopilot == "px4":
            return self.params.get("MPC_XY_CRUISE", self.config.cruise_speed_m_s)
        return self.params.get("WPNAV_SPEED", self.config.cruise_speed_m_s * 100.0) / 100.0

    def _apply_mode_to_state(self) -> None:
        s = self.state
        s.custom_mode = m.flight_mode(self.autopilot, self.mode).custom_mode
        flags = m.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | m.MAV_MODE_FLAG_STABILIZE_ENABLED | m.MAV_MODE_FLAG_GUIDED_ENABLED
        if self.armed:
            flags |= m.MAV_MODE_FLAG_SAFETY_ARMED
        s.base_mode = flags
        s.system_status = c.MAV_STATE_ACTIVE if self.armed else c.MAV_STATE_STANDBY

    def _heartbeat_now(self) -> None:
        s = self.state
        self.fake.send("heartbeat", type=s.mav_type, autopilot=s.mav_autopilot, base_mode=s.base_mode,
                       custom_mode=s.custom_mode, system_status=s.system_status)

    def set_mode(self, name: str, reason: str) -> None:
        """Enter a mode (by its name) and set up what it flies."""
        p = self.physics
        if name != self.mode:
            log.info("sim: %s -> %s (%s)", self.mode, name, reason)
        self.mode = name
        self.modes.append(ModeChange(self.now_s(), time.monotonic(), name, reason))
        if m.is_holding(self.autopilot, name) or name in ("POSCTL", "ALTCTL", "ALT_HOLD", "STABILIZE"):
            self._hold = self._stopping_point()
        elif name == m.mode_for_role(self.autopilot, "offboard").name:
            self._hold = self._stopping_point()  # ArduPilot GUIDED holds until it gets a target
            if self.autopilot == "ardupilot":
                self._setpoint = None
                self._delayed.clear()
        elif name == m.mode_for_role(self.autopilot, "mission").name:
            self._mission.started = self.armed and (self.autopilot == "px4" or not p.landed)
            self._mission.segment_start = self.position_ned
            self._mission.arrived_s = None
        elif name == m.mode_for_role(self.autopilot, "rtl").name:
            self._rtl_phase = "climb"
        self._apply_mode_to_state()
        self._heartbeat_now()

    def _stopping_point(self) -> Vec:
        here, v = self.position_ned, self.velocity_ned
        speed = _norm(v)
        if self.physics.landed:
            return here
        return _add(here, v, speed / (2.0 * self.config.max_accel_m_s2))

    def statustext(self, text: str, severity: int = c.MAV_SEVERITY_INFO) -> None:
        self.statustexts.append(text)
        self.fake.send("statustext", severity=severity, text=text.encode("utf-8")[:50])

    def _recent_setpoint(self) -> bool:
        sp = self._setpoint
        return sp is not None and self.now_s() - sp.vehicle_s <= self.params.get("COM_OF_LOSS_T", 1.0)

    # ------------------------------------------------------------------------------------ commands
    def _cmd_arm(self, msg: Message) -> int:
        if float(msg.param1) >= 0.5:
            if self.armed:
                return c.MAV_RESULT_ACCEPTED
            if self.autopilot == "ardupilot" and self.mode in ("AUTO", "RTL", "LAND", "BRAKE"):
                self.statustext("Arm: Mode not armable", c.MAV_SEVERITY_ERROR)
                return MAV_RESULT_FAILED
            if self.autopilot == "px4" and self.mode == "OFFBOARD" and not self._recent_setpoint():
                self.statustext("Arming denied: no offboard signal", c.MAV_SEVERITY_ERROR)
                return c.MAV_RESULT_DENIED
            if self.autopilot == "px4" and self.mode in ("AUTO.RTL", "AUTO.LAND"):
                self.statustext("Arming denied: not in an arm-capable mode", c.MAV_SEVERITY_ERROR)
                return c.MAV_RESULT_DENIED
            self.armed = True
            self.physics.arm()
            lat, lon, alt = self.ned_to_geodetic(self.position_ned)
            self.state.home = GeoPoint(lat, lon, alt)  # both autopilots set home where they arm
            self._set_home_local(self.position_ned)
            if self.mode == m.mode_for_role(self.autopilot, "mission").name:
                self.set_mode(self.mode, "armed in mission mode")
            self._apply_mode_to_state()
            self._heartbeat_now()
            return c.MAV_RESULT_ACCEPTED
        if not self.physics.landed and int(msg.param2) != FORCE_DISARM_MAGIC:
            self.statustext("Disarming denied: not landed", c.MAV_SEVERITY_ERROR)
            return c.MAV_RESULT_DENIED
        self._disarm("disarm command")
        return c.MAV_RESULT_ACCEPTED

    def _disarm(self, reason: str) -> None:
        self.armed = False
        self.physics.put_down(self.now_s())
        log.info("sim: disarmed (%s)", reason)
        if self.autopilot == "px4" and self.mode in ("AUTO.RTL", "AUTO.LAND", "AUTO.MISSION"):
            self.set_mode("AUTO.LOITER", "landed")
        self._apply_mode_to_state()
        self._heartbeat_now()

    def _cmd_takeoff(self, msg: Message) -> int:
        if not self.armed:
            self.statustext("Takeoff denied: disarmed", c.MAV_SEVERITY_ERROR)
            return c.MAV_RESULT_DENIED
        p7 = float(msg.param7)
        home_down = self.ground_down_m  # home is on the ground where the vehicle armed
        if self.autopilot == "px4":
            rel = p7 - self.state.home.alt_m if math.isfinite(p7) else self.params["MIS_TAKEOFF_ALT"]
        else:
            if self.mode != "GUIDED":
                self.statustext("Takeoff: mode must be GUIDED", c.MAV_SEVERITY_ERROR)
                return MAV_RESULT_FAILED
            if not self.physics.landed:
                return MAV_RESULT_FAILED
            rel = p7 if math.isfinite(p7) else 1.0
        if not rel > 0:
            return MAV_RESULT_FAILED
        x, y, _ = self.position_ned
        self._climb_to = (x, y, home_down - rel)
        if self.autopilot == "px4":
            self.set_mode("AUTO.TAKEOFF", "takeoff command")
        return c.MAV_RESULT_ACCEPTED

    def _cmd_set_mode(self, msg: Message) -> int:
        if not int(msg.param1) & m.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return c.MAV_RESULT_UNSUPPORTED
        mode = m.mode_from_command(self.autopilot, float(msg.param2), float(msg.param3))
        if mode is None:
            self.statustext(f"Unknown mode {msg.param2:g}/{msg.param3:g}", c.MAV_SEVERITY_ERROR)
            return c.MAV_RESULT_DENIED
        if self.autopilot == "px4" and mode.name == "OFFBOARD" and self.armed and not self._recent_setpoint():
            self.statustext("Switching to Offboard denied: no setpoints", c.MAV_SEVERITY_ERROR)
            return c.MAV_RESULT_DENIED
        self.set_mode(mode.name, "DO_SET_MODE")
        return c.MAV_RESULT_ACCEPTED

    def _cmd_mission_start(self, _msg: Message) -> int:
        if not self._mission_items():
            self.statustext("Mission start denied: no mission", c.MAV_SEVERITY_ERROR)
            return c.MAV_RESULT_DENIED
        mission_mode = m.mode_for_role(self.autopilot, "mission").name
        self.set_mode(mission_mode, "MISSION_START")
        self._mission.started = self.armed
        return c.MAV_RESULT_ACCEPTED if self.armed or self.autopilot == "px4" else MAV_RESULT_FAILED

    def _cmd_rtl(self, _msg: Message) -> int:
        self.set_mode(m.mode_for_role(self.autopilot, "rtl").name, "RTL command")
        return c.MAV_RESULT_ACCEPTED

    def _cmd_land(self, _msg: Message) -> int:
        self.set_mode(m.mode_for_role(self.autopilot, "land").name, "LAND command")
        return c.MAV_RESULT_ACCEPTED

    def _cmd_request_message(self, msg: Message) -> int:
        wanted = int(msg.param1)
        if wanted == MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN:
            if not self.config.global_origin:
                return MAV_RESULT_FAILED  # PX4 without a global origin fails the request
            self._send_origin()
        elif wanted == MAVLINK_MSG_ID_ESTIMATOR_STATUS and self.config.stated_accuracy_m is not None:
            a = float(self.config.stated_accuracy_m)
            self.fake.send("estimator_status", time_usec=self.state.time_boot_ms() * 1000, flags=0, vel_ratio=0.0,
                           pos_horiz_ratio=0.0, pos_vert_ratio=0.0, mag_ratio=0.0, hagl_ratio=0.0, tas_ratio=0.0,
                           pos_horiz_accuracy=a, pos_vert_accuracy=a)
        elif wanted == MAVLINK_MSG_ID_LOCAL_POSITION_NED or wanted == MAVLINK_MSG_ID_GLOBAL_POSITION_INT:
            self._send_position()
        elif self._request_fallback is not None:
            return self._request_fallback(msg)
        else:
            return c.MAV_RESULT_UNSUPPORTED
        return c.MAV_RESULT_ACCEPTED

    # ------------------------------------------------------------------------------------ messages
    def _on_setpoint(self, msg: Message) -> None:
        if msg.target_system not in (0, self.state.system_id) or msg.target_component not in (0, self.state.component_id):
            return
        if int(msg.coordinate_frame) != MAV_FRAME_LOCAL_NED:
            log.debug("sim: ignoring a setpoint in frame %d", msg.coordinate_frame)
            return
        self._physics_tick()  # the previous setpoint applies up to this instant
        sp = ReceivedSetpoint(self.now_s(), time.monotonic(), int(msg.coordinate_frame), int(msg.type_mask),
                              (float(msg.x), float(msg.y), float(msg.z)), (float(msg.vx), float(msg.vy), float(msg.vz)),
                              (float(msg.afx), float(msg.afy), float(msg.afz)), float(msg.yaw))
        self.setpoints.append(sp)
        self._setpoint = sp
        self._delayed.push(sp.vehicle_s, sp)

    def _param_value(self, name: str) -> None:
        names = sorted(self.params)
        self.fake.send("param_value", param_id=name.encode("ascii"), param_value=float(self.params[name]),
                       param_type=MAV_PARAM_TYPE_REAL32, param_count=len(names), param_index=names.index(name))

    def _on_param_set(self, msg: Message) -> None:
        name = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode("ascii", "replace")
        name = name.rstrip("\x00")
        self.params[name] = float(msg.param_value)
        self._param_value(name)

    def _on_param_read(self, msg: Message) -> None:
        name = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode("ascii", "replace")
        name = name.rstrip("\x00")
        names = sorted(self.params)
        if not name and 0 <= int(msg.param_index) < len(names):
            name = names[int(msg.param_index)]
        if name in self.params:
            self._param_value(name)

    def _on_param_list(self, _msg: Message) -> None:
        for name in sorted(self.params):
            self._param_value(name)

    def _send_position(self) -> None:
        self._physics_tick()  # report the state as of now, not as of the last physics tick
        p = self.physics
        (x, y, z), (vx, vy, vz) = p.est_position, p.est_velocity
        t_ms = self.state.time_boot_ms()
        self.fake.send("local_position_ned", time_boot_ms=t_ms, x=x, y=y, z=z, vx=vx, vy=vy, vz=vz)
        lat, lon, alt = self.ned_to_geodetic((x, y, z))
        heading = round((p.yaw_deg % 360.0) * 100) % 36000
        self.fake.send("global_position_int", time_boot_ms=t_ms, lat=round(lat * 1e7), lon=round(lon * 1e7),
                       alt=round(alt * 1000), relative_alt=round((alt - self.state.home.alt_m) * 1000),
                       vx=round(vx * 100), vy=round(vy * 100), vz=round(vz * 100), hdg=heading)

    def _set_home_local(self, ned: Vec) -> None:
        # PX4 reports home's local position in HOME_POSITION x, y, z; ArduPilot sends zeros there.
        if self.autopilot == "px4":
            self.state.home_local_ned = (float(ned[0]), float(ned[1]), float(ned[2]))

    def _send_origin(self) -> None:
        o = self.origin
        self.fake.send("gps_global_origin", latitude=round(o.lat_deg * 1e7), longitude=round(o.lon_deg * 1e7),
                       altitude=round(o.alt_m * 1000), time_usec=self.state.time_boot_ms() * 1000)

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
        target = self._behaviour(now)
        if self.physics.step(now, h, target, self.armed):
            self._turn(h, self.physics.velocity)

    def _turn(self, h: float, velocity: Vec) -> None:
        sp = self._setpoint
        p = self.physics
        if self.mode == m.mode_for_role(self.autopilot, "offboard").name and sp is not None:
            if sp.type_mask & IGNORE_YAW:
                return
            want = math.degrees(sp.yaw_rad)
        elif math.hypot(velocity[0], velocity[1]) > 0.5:
            want = math.degrees(math.atan2(velocity[1], velocity[0]))
        else:
            return
        err = (want - p.yaw_deg + 180.0) % 360.0 - 180.0
        step = self.config.yaw_rate_deg_s * h
        p.yaw_deg = (p.yaw_deg + max(-step, min(step, err)) + 180.0) % 360.0 - 180.0

    def _behaviour(self, now: float) -> _Target | None:
        """The target of the current mode (and the mode logic: failsafe, takeoff done, mission, RTL)."""
        p = self.physics
        mode = self.mode
        if not self.armed:
            return None
        if p.landed and self.mode in ("AUTO.RTL", "AUTO.LAND", "RTL", "LAND") \
                and now - p.landed_since_s >= self.config.disarm_after_landing_s and self._descending_done():
            self._disarm("landed")
            return None
        if mode == "AUTO.TAKEOFF" or (mode == "GUIDED" and self._climb_to is not None):
            return self._takeoff(now)
        if mode == m.mode_for_role(self.autopilot, "offboard").name:
            return self._offboard(now)
        if mode == m.mode_for_role(self.autopilot, "mission").name:
            return self._run_mission(now)
        if mode == m.mode_for_role(self.autopilot, "rtl").name:
            return self._rtl()
        if mode == m.mode_for_role(self.autopilot, "land").name:
            return _Target(None, (0.0, 0.0, self.config.land_speed_m_s))
        if self._hold is None:
            self._hold = self.position_ned
        return _Target(self._hold)

    def _descending_done(self) -> bool:
        return self.mode in ("AUTO.LAND", "LAND") or self._rtl_phase == "land"

    def _takeoff(self, _now: float) -> _Target:
        goal = self._climb_to
        assert goal is not None
        here, v = self.position_ned, self.velocity_ned
        if abs(here[2] - goal[2]) < self.config.arrival_tolerance_m and abs(v[2]) < 0.2:
            self._climb_to = None
            if self.autopilot == "px4":
                self.set_mode("AUTO.LOITER", "takeoff complete")
            self._hold = goal
            return _Target(goal)
        return self._goto(goal, here, self.config.climb_speed_m_s)

    def _goto(self, goal: Vec, segment_start: Vec, speed: float) -> _Target:
        """Fly the straight line ``segment_start`` -> ``goal`` at ``speed``, braking to stop at the goal."""
        p = self.position_ned
        to_goal = _sub(goal, p)
        dist = _norm(to_goal)
        if dist < 1e-6:
            return _Target(goal)
        brake = math.sqrt(2.0 * 0.5 * self.config.max_accel_m_s2 * dist)
        along = _clip(to_goal, min(speed, brake))
        # pull back onto the segment (cross-track) with the position gain
        seg = _sub(goal, segment_start)
        seg_len = _norm(seg)
        if seg_len > 1e-6:
            u = (seg[0] / seg_len, seg[1] / seg_len, seg[2] / seg_len)
            rel = _sub(p, segment_start)
            s = max(0.0, min(seg_len, rel[0] * u[0] + rel[1] * u[1] + rel[2] * u[2]))
            closest = _add(segment_start, u, s)
            along = _add(along, _sub(closest, p), self.config.position_gain)
        return _Target(None, along)

    def _offboard(self, now: float) -> _Target:
        latest = self._setpoint
        if self.autopilot == "px4":
            if latest is None or now - latest.vehicle_s > self.params.get("COM_OF_LOSS_T", 1.0):
                self.statustext("Failsafe activated: offboard signal lost, holding", c.MAV_SEVERITY_WARNING)
                self.set_mode("AUTO.LOITER", "offboard signal lost")
                return _Target(self._hold)
        elif latest is None or (self.physics.landed and self._climb_to is None):
            return _Target(self._hold or self.position_ned)  # ArduPilot: setpoints do not lift off
        sp = self._delayed.at(now)  # the setpoint acting now (setpoint_delay_s after it arrived)
        if sp is None:
            return _Target(self._hold or self.position_ned)
        mask = sp.type_mask
        position = None if mask & IGNORE_POSITION == IGNORE_POSITION else sp.position
        stale = self.autopilot == "ardupilot" and now - latest.vehicle_s > self.config.guided_target_timeout_s
        velocity = (0.0, 0.0, 0.0) if stale or mask & IGNORE_VELOCITY == IGNORE_VELOCITY else sp.velocity
        accel = (0.0, 0.0, 0.0) if stale or mask & IGNORE_ACCELERATION == IGNORE_ACCELERATION else sp.acceleration
        if position is None and stale:
            position = self.position_ned
        return _Target(position, velocity, accel)

    def _mission_items(self) -> tuple[MissionItem, ...]:
        return self.state.lists.get(MissionType.MISSION, ())

    def _item_ned(self, item: MissionItem) -> Vec:
        if item.frame in (0, 5):  # AMSL
            alt = float(item.z)
        else:  # relative to home (3, 6) and, simplified, terrain frames
            alt = self.state.home.alt_m + float(item.z)
        if item.x == 0 and item.y == 0:
            lat, lon, _ = self.ned_to_geodetic(self.position_ned)
            return self.geodetic_to_ned(lat, lon, alt)
        return self.geodetic_to_ned(item.x / 1e7, item.y / 1e7, alt)

    def _acceptance_radius(self, item: MissionItem) -> float:
        if item.param2 > 0:
            return float(item.param2)
        if self.autopilot == "px4":
            return self.params.get("NAV_ACC_RAD", 2.0)
        return self.params.get("WPNAV_RADIUS", 200.0) / 100.0

    def _advance(self, reached: int | None) -> None:
        if reached is not None:
            self.fake.send("mission_item_reached", seq=reached)
        items = self._mission_items()
        self._mission.segment_start = self.position_ned
        self._mission.arrived_s = None
        if self.state.current_seq + 1 < len(items):
            self.state.current_seq += 1
        else:
            self._mission.started = False
            self._hold = self.position_ned
            if self.autopilot == "px4":
                self.set_mode("AUTO.LOITER", "mission finished")
        self.fake.mission.send_current()

    def _run_mission(self, now: float) -> _Target:
        mission = self._mission
        items = self._mission_items()
        first = 1 if self.state.home_at_seq0 else 0
        if not mission.started or not items or self.state.current_seq >= len(items):
            return _Target(self._hold or self.position_ned)
        if self.state.current_seq < first:
            self.state.current_seq = first
        seq = self.state.current_seq
        item = items[seq]
        p = self._estimate()
        cmd = int(item.command)
        if cmd == MavCmd.DO_CHANGE_SPEED:
            if item.param2 > 0:
                mission.speed_m_s = float(item.param2)
            self._advance(None)
            return _Target(p.position)
        if cmd == MavCmd.NAV_TAKEOFF:
            goal_alt = self._item_ned(item)[2]
            goal = (p.position[0], p.position[1], goal_alt) if mission.segment_start is None \
                else (mission.segment_start[0], mission.segment_start[1], goal_alt)
            if abs(p.position[2] - goal_alt) < max(0.1, self.config.arrival_tolerance_m):
                self._advance(seq)
                return _Target(goal)
            return self._goto(goal, mission.segment_start or p.position, self.config.climb_speed_m_s)
        if cmd == MavCmd.NAV_RETURN_TO_LAUNCH:
            self.fake.send("mission_item_reached", seq=seq)
            self.set_mode(m.mode_for_role(self.autopilot, "rtl").name, "mission RTL item")
            return _Target(p.position)
        if cmd == MavCmd.NAV_LAND:
            goal = self._item_ned(item)
            goal = (goal[0], goal[1], p.position[2])
            if math.hypot(goal[0] - p.position[0], goal[1] - p.position[1]) < max(0.3, self.config.arrival_tolerance_m):
                self.set_mode(m.mode_for_role(self.autopilot, "land").name, "mission LAND item")
                return _Target(None, (0.0, 0.0, self.config.land_speed_m_s))
            return self._goto(goal, mission.segment_start or p.position, mission.speed_m_s)
        if cmd in (MavCmd.NAV_WAYPOINT, MavCmd.NAV_LOITER_UNLIM, MavCmd.NAV_LOITER_TIME):
            goal = self._item_ned(item)
            if mission.arrived_s is None and _norm(_sub(goal, p.position)) <= self._acceptance_radius(item):
                mission.arrived_s = now
                if cmd == MavCmd.NAV_LOITER_UNLIM:
                    self.fake.send("mission_item_reached", seq=seq)
            if mission.arrived_s is not None:
                hold_s = float(item.param1) if cmd != MavCmd.NAV_LOITER_UNLIM else math.inf
                if now - mission.arrived_s >= hold_s:
                    self._advance(seq)
                    return _Target(None, p.velocity)  # fly on: the next item steers from the next step
                return _Target(goal)
            return self._goto(goal, mission.segment_start or p.position, mission.speed_m_s)
        self._advance(None)  # a command the simulation does not model: skip it
        return _Target(p.position)

    def _rtl(self) -> _Target:
        p = self._estimate()
        home = self.geodetic_to_ned(self.state.home.lat_deg, self.state.home.lon_deg, self.state.home.alt_m)
        rtl_down = home[2] - self.config.rtl_alt_m
        if self._rtl_phase == "climb":
            goal = (p.position[0], p.position[1], min(p.position[2], rtl_down))
            if abs(p.position[2] - goal[2]) < max(0.2, self.config.arrival_tolerance_m):
                self._rtl_phase = "return"
                self._mission.segment_start = p.position
            return self._goto(goal, goal, self.config.climb_speed_m_s)
        if self._rtl_phase == "return":
            goal = (home[0], home[1], p.position[2] if self._mission.segment_start is None
                    else self._mission.segment_start[2])
            near = max(0.3, self.config.arrival_tolerance_m)
            if math.hypot(goal[0] - p.position[0], goal[1] - p.position[1]) < near and _norm(p.velocity) < 0.3:
                self._rtl_phase = "land"
            return self._goto(goal, self._mission.segment_start or p.position, self.config.rtl_speed_m_s)
        return _Target(None, (0.0, 0.0, self.config.land_speed_m_s))


def spawn_below_start(spec: Any) -> GeoPoint:
    """Where a vehicle stands to fly a mission: on the ground (home's altitude) below its start."""
    lat, lon, _ = enu_to_geodetic(np.array([[spec.start[0], spec.start[1], 0.0]]), spec.home)
    return GeoPoint(float(lat[0]), float(lon[0]), float(spec.home.alt_amsl_m))


def make_sim_autopilot(autopilot: str = "px4", config: SimConfig = SimConfig(),
                       **fake_options: Any) -> tuple[FakeAutopilot, SimVehicle]:
    """A FakeAutopilot with a SimVehicle attached (not started): ``with fake: ...`` runs it."""
    fake = FakeAutopilot(autopilot, **fake_options)
    return fake, SimVehicle(fake, config)
