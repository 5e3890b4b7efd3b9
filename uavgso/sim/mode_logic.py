"""The simulated vehicle's modes: which one it is in, what each flies, and the commands that change them.

PX4 (OFFBOARD, AUTO.MISSION, AUTO.LOITER, AUTO.TAKEOFF, AUTO.RTL, AUTO.LAND, POSCTL, ...) or ArduPilot
Copter (GUIDED, AUTO, LOITER, BRAKE, RTL, LAND, STABILIZE, ...), changed by MAV_CMD_DO_SET_MODE and
reported in HEARTBEAT (an extra HEARTBEAT goes out at each change). PX4 refuses OFFBOARD while armed
without a setpoint in the last ``COM_OF_LOSS_T`` and drops from OFFBOARD into Hold when setpoints stop for
longer; ArduPilot refuses arming in AUTO, RTL, LAND and BRAKE, and GUIDED keeps its last position target but
drops velocity and acceleration targets after ``guided_target_timeout_s``. Arming sets home where the
vehicle stands. Takeoff: PX4 reads param7 as AMSL altitude (NaN: MIS_TAKEOFF_ALT) and goes AUTO.TAKEOFF
then AUTO.LOITER; ArduPilot needs GUIDED, reads param7 as altitude above home and stays GUIDED. RTL climbs
to ``rtl_alt_m``, returns above home, lands and disarms.
"""

from __future__ import annotations

import logging
import math
from typing import TYPE_CHECKING

from ..autopilot import modes as m
from ..autopilot import mavlink as c
from ..link.endpoint import Message
from ..mission.items import GeoPoint
from .dynamics import Target, Vec, add, norm

if TYPE_CHECKING:
    from .vehicle import SimVehicle

log = logging.getLogger(__name__)


class FlightModes:
    """The mode state machine of one simulated vehicle (arming included)."""

    def __init__(self, vehicle: "SimVehicle") -> None:
        self.v = vehicle
        self.autopilot = vehicle.autopilot
        self.armed = False
        self.mode = "AUTO.LOITER" if self.autopilot == "px4" else "STABILIZE"
        self.hold: Vec | None = None
        self.climb_to: Vec | None = None  # takeoff target
        self.rtl_phase = ""

    def role(self, role: str) -> str:
        return m.mode_for_role(self.autopilot, role).name

    # ------------------------------------------------------------------------------------ mode changes
    def apply_to_state(self) -> None:
        """HEARTBEAT's fields for the current mode and arming state."""
        s = self.v.state
        s.custom_mode = m.flight_mode(self.autopilot, self.mode).custom_mode
        flags = c.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | c.MAV_MODE_FLAG_STABILIZE_ENABLED | c.MAV_MODE_FLAG_GUIDED_ENABLED
        if self.armed:
            flags |= c.MAV_MODE_FLAG_SAFETY_ARMED
        s.base_mode = flags
        s.system_status = c.MAV_STATE_ACTIVE if self.armed else c.MAV_STATE_STANDBY

    def heartbeat_now(self) -> None:
        s = self.v.state
        self.v.fake.send("heartbeat", type=s.mav_type, autopilot=s.mav_autopilot, base_mode=s.base_mode,
                         custom_mode=s.custom_mode, system_status=s.system_status)

    def set(self, name: str, reason: str) -> None:
        """Enter a mode (by its name) and set up what it flies."""
        v = self.v
        if name != self.mode:
            log.info("sim: %s -> %s (%s)", self.mode, name, reason)
        self.mode = name
        v.modes.append(v.mode_change(name, reason))
        if m.is_holding(self.autopilot, name) or name in ("POSCTL", "ALTCTL", "ALT_HOLD", "STABILIZE"):
            self.hold = self._stopping_point()
        elif name == self.role("offboard"):
            self.hold = self._stopping_point()  # ArduPilot GUIDED holds until it gets a target
            if self.autopilot == "ardupilot":
                v.forget_setpoints()
        elif name == self.role("mission"):
            v.mission.enter()
        elif name == self.role("rtl"):
            self.rtl_phase = "climb"
        self.apply_to_state()
        self.heartbeat_now()

    def _stopping_point(self) -> Vec:
        v = self.v
        here, vel = v.position_ned, v.velocity_ned
        if v.physics.landed:
            return here
        return add(here, vel, norm(vel) / (2.0 * v.config.max_accel_m_s2))

    def _recent_setpoint(self) -> bool:
        sp = self.v.latest_setpoint
        return sp is not None and self.v.now_s() - sp.vehicle_s <= self.v.params.get("COM_OF_LOSS_T", 1.0)

    # ------------------------------------------------------------------------------------ commands
    def cmd_arm(self, msg: Message) -> int:
        v = self.v
        if float(msg.param1) >= 0.5:
            if self.armed:
                return c.MAV_RESULT_ACCEPTED
            if self.autopilot == "ardupilot" and self.mode in ("AUTO", "RTL", "LAND", "BRAKE"):
                v.statustext("Arm: Mode not armable", c.MAV_SEVERITY_ERROR)
                return c.MAV_RESULT_FAILED
            if self.autopilot == "px4" and self.mode == "OFFBOARD" and not self._recent_setpoint():
                v.statustext("Arming denied: no offboard signal", c.MAV_SEVERITY_ERROR)
                return c.MAV_RESULT_DENIED
            if self.autopilot == "px4" and self.mode in ("AUTO.RTL", "AUTO.LAND"):
                v.statustext("Arming denied: not in an arm-capable mode", c.MAV_SEVERITY_ERROR)
                return c.MAV_RESULT_DENIED
            self.armed = True
            v.physics.arm()
            lat, lon, alt = v.ned_to_geodetic(v.position_ned)
            v.state.home = GeoPoint(lat, lon, alt)  # both autopilots set home where they arm
            v.set_home_local(v.position_ned)
            if self.mode == self.role("mission"):
                self.set(self.mode, "armed in mission mode")
            self.apply_to_state()
            self.heartbeat_now()
            return c.MAV_RESULT_ACCEPTED
        if not v.physics.landed and int(msg.param2) != c.FORCE_DISARM_MAGIC:
            v.statustext("Disarming denied: not landed", c.MAV_SEVERITY_ERROR)
            return c.MAV_RESULT_DENIED
        self.disarm("disarm command")
        return c.MAV_RESULT_ACCEPTED

    def disarm(self, reason: str) -> None:
        self.armed = False
        self.v.physics.put_down(self.v.now_s())
        log.info("sim: disarmed (%s)", reason)
        if self.autopilot == "px4" and self.mode in ("AUTO.RTL", "AUTO.LAND", "AUTO.MISSION"):
            self.set("AUTO.LOITER", "landed")
        self.apply_to_state()
        self.heartbeat_now()

    def cmd_takeoff(self, msg: Message) -> int:
        v = self.v
        if not self.armed:
            v.statustext("Takeoff denied: disarmed", c.MAV_SEVERITY_ERROR)
            return c.MAV_RESULT_DENIED
        p7 = float(msg.param7)
        home_down = v.ground_down_m  # home is on the ground where the vehicle armed
        if self.autopilot == "px4":
            rel = p7 - v.state.home.alt_m if math.isfinite(p7) else v.params["MIS_TAKEOFF_ALT"]
        else:
            if self.mode != "GUIDED":
                v.statustext("Takeoff: mode must be GUIDED", c.MAV_SEVERITY_ERROR)
                return c.MAV_RESULT_FAILED
            if not v.physics.landed:
                return c.MAV_RESULT_FAILED
            rel = p7 if math.isfinite(p7) else 1.0
        if not rel > 0:
            return c.MAV_RESULT_FAILED
        x, y, _ = v.position_ned
        self.climb_to = (x, y, home_down - rel)
        if self.autopilot == "px4":
            self.set("AUTO.TAKEOFF", "takeoff command")
        return c.MAV_RESULT_ACCEPTED

    def cmd_set_mode(self, msg: Message) -> int:
        v = self.v
        if not int(msg.param1) & c.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return c.MAV_RESULT_UNSUPPORTED
        mode = m.mode_from_command(self.autopilot, float(msg.param2), float(msg.param3))
        if mode is None:
            v.statustext(f"Unknown mode {msg.param2:g}/{msg.param3:g}", c.MAV_SEVERITY_ERROR)
            return c.MAV_RESULT_DENIED
        if self.autopilot == "px4" and mode.name == "OFFBOARD" and self.armed and not self._recent_setpoint():
            v.statustext("Switching to Offboard denied: no setpoints", c.MAV_SEVERITY_ERROR)
            return c.MAV_RESULT_DENIED
        self.set(mode.name, "DO_SET_MODE")
        return c.MAV_RESULT_ACCEPTED

    def cmd_mission_start(self, _msg: Message) -> int:
        v = self.v
        if not v.mission.items():
            v.statustext("Mission start denied: no mission", c.MAV_SEVERITY_ERROR)
            return c.MAV_RESULT_DENIED
        self.set(self.role("mission"), "MISSION_START")
        v.mission.started = self.armed
        return c.MAV_RESULT_ACCEPTED if self.armed or self.autopilot == "px4" else c.MAV_RESULT_FAILED

    def cmd_rtl(self, _msg: Message) -> int:
        self.set(self.role("rtl"), "RTL command")
        return c.MAV_RESULT_ACCEPTED

    def cmd_land(self, _msg: Message) -> int:
        self.set(self.role("land"), "LAND command")
        return c.MAV_RESULT_ACCEPTED

    # ------------------------------------------------------------------------------------ what each mode flies
    def target(self, now: float) -> Target | None:
        """The target of the current mode (and the mode logic: failsafe, takeoff done, mission, RTL)."""
        v = self.v
        p = v.physics
        mode = self.mode
        if not self.armed:
            return None
        if p.landed and self.mode in ("AUTO.RTL", "AUTO.LAND", "RTL", "LAND") \
                and now - p.landed_since_s >= v.config.disarm_after_landing_s and self._descending_done():
            self.disarm("landed")
            return None
        if mode == "AUTO.TAKEOFF" or (mode == "GUIDED" and self.climb_to is not None):
            return self._takeoff()
        if mode == self.role("offboard"):
            return self._offboard(now)
        if mode == self.role("mission"):
            return v.mission.target(now)
        if mode == self.role("rtl"):
            return self._rtl()
        if mode == self.role("land"):
            return Target(None, (0.0, 0.0, v.config.land_speed_m_s))
        if self.hold is None:
            self.hold = v.position_ned
        return Target(self.hold)

    def _descending_done(self) -> bool:
        return self.mode in ("AUTO.LAND", "LAND") or self.rtl_phase == "land"

    def _takeoff(self) -> Target:
        v = self.v
        goal = self.climb_to
        assert goal is not None
        here, vel = v.position_ned, v.velocity_ned
        if abs(here[2] - goal[2]) < v.config.arrival_tolerance_m and abs(vel[2]) < 0.2:
            self.climb_to = None
            if self.autopilot == "px4":
                self.set("AUTO.LOITER", "takeoff complete")
            self.hold = goal
            return Target(goal)
        return v.goto(goal, here, v.config.climb_speed_m_s)

    def _offboard(self, now: float) -> Target:
        v = self.v
        latest = v.latest_setpoint
        if self.autopilot == "px4":
            if latest is None or now - latest.vehicle_s > v.params.get("COM_OF_LOSS_T", 1.0):
                v.statustext("Failsafe activated: offboard signal lost, holding", c.MAV_SEVERITY_WARNING)
                self.set("AUTO.LOITER", "offboard signal lost")
                return Target(self.hold)
        elif latest is None or (v.physics.landed and self.climb_to is None):
            return Target(v.holding_point())  # ArduPilot: setpoints do not lift off
        sp = v.acting_setpoint(now)  # the setpoint acting now (setpoint_delay_s after it arrived)
        if sp is None:
            return Target(v.holding_point())
        mask = sp.type_mask
        position = None if mask & c.IGNORE_POSITION == c.IGNORE_POSITION else sp.position
        stale = self.autopilot == "ardupilot" and now - latest.vehicle_s > v.config.guided_target_timeout_s
        velocity = (0.0, 0.0, 0.0) if stale or mask & c.IGNORE_VELOCITY == c.IGNORE_VELOCITY else sp.velocity
        accel = (0.0, 0.0, 0.0) if stale or mask & c.IGNORE_ACCELERATION == c.IGNORE_ACCELERATION else sp.acceleration
        if position is None and stale:
            position = v.position_ned
        return Target(position, velocity, accel)

    def _rtl(self) -> Target:
        v = self.v
        mission, config = v.mission, v.config
        position, velocity = v.position_ned, v.velocity_ned
        home = v.geodetic_to_ned(v.state.home.lat_deg, v.state.home.lon_deg, v.state.home.alt_m)
        rtl_down = home[2] - config.rtl_alt_m
        if self.rtl_phase == "climb":
            goal = (position[0], position[1], min(position[2], rtl_down))
            if abs(position[2] - goal[2]) < max(0.2, config.arrival_tolerance_m):
                self.rtl_phase = "return"
                mission.segment_start = position
            return v.goto(goal, goal, config.climb_speed_m_s)
        if self.rtl_phase == "return":
            goal = (home[0], home[1], position[2] if mission.segment_start is None else mission.segment_start[2])
            near = max(0.3, config.arrival_tolerance_m)
            if math.hypot(goal[0] - position[0], goal[1] - position[1]) < near and norm(velocity) < 0.3:
                self.rtl_phase = "land"
            return v.goto(goal, mission.segment_start or position, config.rtl_speed_m_s)
        return Target(None, (0.0, 0.0, config.land_speed_m_s))

