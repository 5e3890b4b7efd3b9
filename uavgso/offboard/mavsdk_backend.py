"""Offboard through MAVSDK 4 (the ctypes binding of libcmavsdk, its synchronous ``mavsdk`` API).

* Setpoints: ``Offboard.set_position_velocity_ned`` (or ``set_position_velocity_acceleration_ned``).
  MAVSDK sends each one at once and also repeats the last one at 20 Hz (wall) by itself until
  ``Offboard.stop``; its masks are the same as the pymavlink backend's (2496 / 2048).
* Modes: ``Offboard.start`` (PX4 OFFBOARD, ArduPilot GUIDED), ``Action.hold`` (PX4 AUTO.LOITER;
  ArduPilot BRAKE, MAVSDK's mapping), ``Offboard.stop`` (MAVSDK stops its stream, then commands Hold
  or BRAKE again). Arm: ``Action.arm``. Takeoff: ``Action.set_takeoff_altitude`` (a parameter,
  MIS_TAKEOFF_ALT, on PX4; kept by MAVSDK for ArduPilot) and ``Action.takeoff`` (MAVSDK switches an
  ArduPilot vehicle to GUIDED first). Every command runs through its ``*_async`` form, so the caller
  keeps streaming while it waits.
* Telemetry: ``Telemetry.subscribe_position_velocity_ned`` (from LOCAL_POSITION_NED; MAVSDK does not
  pass the vehicle's timestamp on), ``subscribe_flight_mode``, ``subscribe_armed``, ``home`` and
  ``get_gps_global_origin``.

MAVSDK's log goes to the ``mavsdk`` logger instead of stdout while a backend is open.
"""

from __future__ import annotations

import json
import logging
import math
import threading
import time
from collections.abc import Callable
from typing import Any

from ..autopilot import modes
from ..errors import ConnectionTimeout, LinkError, UsageError
from ..mission.items import GeoPoint
from .backend import PendingCommand, PositionSample, VehicleGeo, VehicleStatus
from .setpoints import Setpoint

log = logging.getLogger(__name__)
_FIRST_STATE_S = 3.0  # the first armed and mode callbacks come with a heartbeat (>= 1 Hz)
_CLOSE_WAIT_S = 3.0  # how long close() waits for commands still in flight (MAVSDK gives up after ~2 s)
_sdk_log = logging.getLogger("mavsdk")

#: MAVSDK's FlightMode names -> our mode names, per autopilot. MAVSDK folds ArduPilot modes into its own set
#: (LOITER and BRAKE both read HOLD): HOLD is reported as BRAKE, the mode MAVSDK's own hold and stop command.
_PX4_NAMES = {"READY": "AUTO.READY", "TAKEOFF": "AUTO.TAKEOFF", "HOLD": "AUTO.LOITER", "MISSION": "AUTO.MISSION",
              "RETURN_TO_LAUNCH": "AUTO.RTL", "LAND": "AUTO.LAND", "OFFBOARD": "OFFBOARD", "MANUAL": "MANUAL",
              "ALTCTL": "ALTCTL", "POSCTL": "POSCTL", "ACRO": "ACRO", "STABILIZED": "STABILIZED"}
_ARDUPILOT_NAMES = {"TAKEOFF": "GUIDED", "HOLD": "BRAKE", "MISSION": "AUTO", "RETURN_TO_LAUNCH": "RTL",
                    "LAND": "LAND", "OFFBOARD": "GUIDED", "MANUAL": "STABILIZE", "ALTCTL": "ALT_HOLD",
                    "POSCTL": "POSHOLD", "ACRO": "ACRO", "STABILIZED": "STABILIZE"}


class _SdkCommand(PendingCommand):
    """A MAVSDK ``*_async`` call, finished by its callback (on MAVSDK's thread)."""

    def __init__(self, name: str, start: Any, success: Any) -> None:
        super().__init__(name)
        self._success = success

        self.answered = threading.Event()  # set by MAVSDK's callback (a timed-out wait() does not set it)

        def done(result: Any, _user_data: Any) -> None:
            self.answered.set()
            ok = result == self._success
            self.finish(ok, None if ok else f"{self.name} failed: {getattr(result, 'name', result)}")

        start(done)


class _DirectCommand(PendingCommand):
    """A COMMAND_LONG sent with MAVSDK's MavlinkDirect plugin (for what Action and Offboard cannot do,
    such as selecting ArduPilot's GUIDED mode without a setpoint); MAVSDK retransmits and waits for the ACK."""

    def __init__(self, name: str, direct: Any, target: tuple[int, int], command: int, params: list[float]) -> None:
        super().__init__(name)
        from mavsdk.plugins.mavlink_direct import MavlinkDirectResult, MavlinkMessage

        fields = {"target_system": target[0], "target_component": target[1], "command": command, "confirmation": 0}
        fields.update({f"param{i + 1}": (0.0 if math.isnan(v) else v) for i, v in enumerate(params)})

        self.answered = threading.Event()

        def done(result: Any, ack: Any, _user_data: Any) -> None:
            self.answered.set()
            if result != MavlinkDirectResult.SUCCESS:
                self.finish(False, f"{self.name} failed: {getattr(result, 'name', result)}")
                return
            try:
                code = int(json.loads(ack.fields_json).get("result", -1))
            except (ValueError, TypeError, AttributeError):
                code = -1
            self.finish(code == 0, None if code == 0 else f"{self.name} failed: MAV_RESULT {code}")

        direct.send_command_async(MavlinkMessage(message_name="COMMAND_LONG", target_system_id=target[0],
                                                 target_component_id=target[1], fields_json=json.dumps(fields)), done)


class MavsdkBackend:
    """An :class:`~uavgso.offboard.backend.OffboardBackend` on MAVSDK, given a MAVSDK connection URL."""

    name = "mavsdk"
    sees_vehicle_time = False

    def __init__(self, url: str, *, autopilot: str | None = None, connect_timeout_s: float = 10.0,
                 acceleration: bool = False) -> None:
        self.url = url
        self.autopilot = autopilot or ""
        self._autopilot_override = autopilot
        self.connect_timeout_s = connect_timeout_s
        self.acceleration = acceleration
        self._lock = threading.Lock()
        self._sdk: Any = None
        self._system: Any = None
        self._offboard: Any = None
        self._action: Any = None
        self._telemetry: Any = None
        self._direct: Any = None
        self._mode = ""
        self._armed = False
        self._armed_known, self._mode_known = threading.Event(), threading.Event()
        self._last_heard = 0.0
        self._latest: PositionSample | None = None
        self._new_positions: list[PositionSample] = []
        self._log_routed = False
        self._pending: list[Any] = []  # _SdkCommand / _DirectCommand not answered yet

    # ------------------------------------------------------------------------------------ lifecycle
    def open(self) -> None:
        import mavsdk
        from mavsdk import Autopilot, ComponentType, Configuration, ConnectionResult, Mavsdk
        from mavsdk.plugins.action import Action
        from mavsdk.plugins.mavlink_direct import MavlinkDirect
        from mavsdk.plugins.offboard import Offboard
        from mavsdk.plugins.telemetry import Telemetry

        levels = {0: logging.DEBUG, 1: logging.INFO, 2: logging.WARNING, 3: logging.ERROR}
        mavsdk.log_subscribe(lambda level, message, _file, _line:
                             _sdk_log.log(levels.get(int(level), logging.INFO), message) or True)
        self._log_routed = True
        self._sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
        result = self._sdk.add_any_connection(self.url)
        if result != ConnectionResult.SUCCESS:
            self.close()
            raise LinkError(f"MAVSDK cannot open {self.url}: {getattr(result, 'name', result)}")
        system = self._sdk.first_autopilot(self.connect_timeout_s)
        if system is None:
            self.close()
            raise ConnectionTimeout(f"MAVSDK found no autopilot on {self.url} within {self.connect_timeout_s:g} s")
        self._system = system
        detected = ""
        deadline = time.monotonic() + 2.0
        while time.monotonic() < deadline:
            kind = system.autopilot_type()
            if kind == Autopilot.PX4:
                detected = "px4"
            elif kind == Autopilot.ARDUPILOT:
                detected = "ardupilot"
            if detected:
                break
            time.sleep(0.02)
        if self._autopilot_override is None:
            if not detected:
                self.close()
                raise UsageError("MAVSDK cannot tell whether the vehicle is PX4 or ArduPilot: pass --autopilot")
            self.autopilot = detected
        self._offboard = Offboard(system)
        self._action = Action(system)
        self._telemetry = Telemetry(system)
        self._direct = MavlinkDirect(system)
        try:  # ArduPilot streams nothing until asked; PX4 takes the rate too
            self._telemetry.set_rate_position_velocity_ned(50.0)
        except Exception as exc:  # noqa: BLE001 - a vehicle that refuses keeps its own rate
            log.info("MAVSDK could not set the position rate: %s", exc)
        self._telemetry.subscribe_position_velocity_ned(self._on_position)
        self._telemetry.subscribe_flight_mode(self._on_mode)
        self._telemetry.subscribe_armed(self._on_armed)
        # The armed flag and the mode are False and "" until MAVSDK's first callbacks (the next heartbeat,
        # up to a second away): deciding on them earlier said "not armed" of a flying vehicle.
        deadline = time.monotonic() + _FIRST_STATE_S
        while not (self._armed_known.is_set() and self._mode_known.is_set()):
            if time.monotonic() > deadline:
                self.close()
                raise ConnectionTimeout(f"MAVSDK reported no armed state and flight mode of the vehicle on {self.url}")
            time.sleep(0.01)
        log.info("MAVSDK connected to %s autopilot on %s", self.autopilot, self.url)

    def close(self) -> None:
        # Destroy the Mavsdk instance first: it destroys its systems and their plugins in order. Dropping a
        # plugin object first would run its __del__ (a plugin destroy) while MAVSDK still calls into it.
        deadline = time.monotonic() + _CLOSE_WAIT_S
        for command in self._pending:
            command.answered.wait(max(0.0, deadline - time.monotonic()))
        self._pending = []
        sdk, self._sdk = self._sdk, None
        if sdk is not None:
            sdk.destroy()
        self._offboard = self._action = self._telemetry = self._direct = self._system = None
        if self._log_routed:
            import mavsdk

            mavsdk.log_unsubscribe()
            self._log_routed = False

    # ------------------------------------------------------------------------------------ telemetry (MAVSDK thread)
    def _on_position(self, pv: Any, _user_data: Any = None) -> None:
        now = time.monotonic()
        sample = PositionSample(now, (pv.position.north_m, pv.position.east_m, pv.position.down_m),
                                (pv.velocity.north_m_s, pv.velocity.east_m_s, pv.velocity.down_m_s))
        with self._lock:
            self._latest = sample
            self._new_positions.append(sample)
            self._last_heard = now

    def _on_mode(self, mode: Any, _user_data: Any = None) -> None:
        table = _PX4_NAMES if self.autopilot == "px4" else _ARDUPILOT_NAMES
        with self._lock:
            self._mode = table.get(getattr(mode, "name", str(mode)), "")
            self._last_heard = time.monotonic()
        self._mode_known.set()

    def _on_armed(self, armed: Any, _user_data: Any = None) -> None:
        with self._lock:
            self._armed = bool(armed)
        self._armed_known.set()

    def status(self) -> VehicleStatus:
        with self._lock:
            return VehicleStatus(self._mode, self._armed, self._last_heard, self._latest)

    def drain_positions(self) -> list[PositionSample]:
        with self._lock:
            out, self._new_positions = self._new_positions, []
        return out

    def geo(self, timeout_s: float) -> VehicleGeo:
        """GPS_GLOBAL_ORIGIN, and a HOME_POSITION asked for now (MAV_CMD_REQUEST_MESSAGE through MavlinkDirect):
        ``Telemetry.home()`` is the last one MAVSDK heard, which right after arming can be the home of
        before (PX4 moves it at arming, and on the ground its altitude jumped by a metre)."""
        from mavsdk.plugins.telemetry import TelemetryError

        origin = None
        try:
            o = self._telemetry.get_gps_global_origin()
            origin = GeoPoint(o.latitude_deg, o.longitude_deg, o.altitude_m)
        except TelemetryError as exc:
            log.warning("MAVSDK got no GPS_GLOBAL_ORIGIN: %s", exc)
        fresh = self._requested("HOME_POSITION", 242, lambda f: (
            GeoPoint(f["latitude"] / 1e7, f["longitude"] / 1e7, f["altitude"] / 1000.0),
            (float(f["x"]), float(f["y"]), float(f["z"]))), timeout_s)
        if fresh is not None:
            return VehicleGeo(origin, *fresh)
        h = self._telemetry.home()
        values = (h.latitude_deg, h.longitude_deg, h.absolute_altitude_m)
        home = GeoPoint(*values) if all(math.isfinite(v) for v in values) else None
        return VehicleGeo(origin, home)

    def position_accuracy(self, timeout_s: float) -> tuple[float, float] | None:
        """ESTIMATOR_STATUS asked for through MavlinkDirect (MAVSDK's telemetry does not carry it)."""
        return self._requested("ESTIMATOR_STATUS", 230, lambda f: (float(f["pos_horiz_accuracy"]),
                                                                   float(f["pos_vert_accuracy"])), timeout_s)

    def _requested(self, name: str, msg_id: int, parse: Callable[[dict[str, Any]], Any], timeout_s: float) -> Any:
        """Message ``name`` asked for now (MAV_CMD_REQUEST_MESSAGE through MavlinkDirect), parsed from its
        fields; None if none came within ``timeout_s``."""
        got: list[Any] = []

        def on_message(message: Any, _user_data: Any = None) -> None:
            try:
                got.append(parse(json.loads(message.fields_json)))
            except (ValueError, KeyError, TypeError) as exc:
                log.warning("unreadable %s: %s", name, exc)

        handle = self._direct.subscribe_message(name, on_message)
        try:
            self._track(_DirectCommand(f"request {name}", self._direct, (self._system_id(), 1), 512,
                                       [float(msg_id), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]))
            deadline = time.monotonic() + timeout_s
            while not got and time.monotonic() < deadline:
                time.sleep(0.02)
        finally:
            self._direct.unsubscribe_message(handle)
        return got[-1] if got else None

    def read_params(self, names: list[str], timeout_s: float = 3.0) -> dict[str, float]:
        """The named float parameters (MAVSDK's Param plugin); missing ones are left out."""
        from mavsdk.plugins.param import Param, ParamError

        param = Param(self._system)
        values: dict[str, float] = {}
        deadline = time.monotonic() + timeout_s
        for name in names:
            if time.monotonic() > deadline:
                break
            try:
                values[name] = float(param.get_param_float(name))
            except ParamError as exc:
                log.info("MAVSDK could not read %s: %s", name, exc)
        return values

    # ------------------------------------------------------------------------------------ setpoints
    def send_setpoint(self, setpoint: Setpoint) -> None:
        from mavsdk.plugins.offboard import AccelerationNed, OffboardError, PositionNedYaw, VelocityNedYaw

        (n, e, d), (vn, ve, vd) = setpoint.position_ned_m, setpoint.velocity_ned_m_s
        yaw = setpoint.yaw_deg
        try:
            if self.acceleration and setpoint.acceleration_ned_m_s2 is not None:
                an, ae, ad = setpoint.acceleration_ned_m_s2
                self._offboard.set_position_velocity_acceleration_ned(
                    PositionNedYaw(n, e, d, yaw), VelocityNedYaw(vn, ve, vd, yaw), AccelerationNed(an, ae, ad))
            else:
                self._offboard.set_position_velocity_ned(PositionNedYaw(n, e, d, yaw), VelocityNedYaw(vn, ve, vd, yaw))
        except OffboardError as exc:
            raise LinkError(f"MAVSDK refused a setpoint: {exc}") from None

    def stop_setpoints(self) -> None:
        """``Offboard.stop``: MAVSDK stops its own 20 Hz resend at once, then commands Hold/BRAKE (not awaited
        here; :meth:`close` waits for it)."""
        from mavsdk.plugins.offboard import OffboardResult

        if self._offboard is not None:
            self._track(_SdkCommand("stop offboard", self._offboard.stop_async, OffboardResult.SUCCESS))

    def _track(self, command: Any) -> PendingCommand:
        """Remember a command until it is answered: MAVSDK must not be destroyed while one is in flight (its
        callback would then jump into a destroyed plugin)."""
        self._pending = [c for c in self._pending if not c.answered.is_set()]
        self._pending.append(command)
        return command

    # ------------------------------------------------------------------------------------ commands
    def _action_result(self) -> Any:
        from mavsdk.plugins.action import ActionResult

        return ActionResult.SUCCESS

    def prepare_to_arm(self, mode: str) -> PendingCommand | None:
        """PX4: ``Action.hold`` if needed. ArduPilot: GUIDED by a direct DO_SET_MODE (``Offboard.start``
        needs a setpoint, and ``Action.takeoff`` switches only after arming, which RTL or AUTO refuse)."""
        if not modes.needs_mode_before_arming(self.autopilot, mode):
            return None
        if self.autopilot == "px4":
            return self.hold()
        return self.direct_mode("GUIDED")

    def direct_mode(self, name: str) -> PendingCommand:
        """MAV_CMD_DO_SET_MODE to the mode called ``name``, through MavlinkDirect."""
        mode = modes.flight_mode(self.autopilot, name)
        with self._lock:
            armed = self._armed
        p1, p2, p3 = mode.set_mode_params(armed)
        target = (self._system_id(), 1)
        return self._track(_DirectCommand(f"switch to {mode.name}", self._direct, target, 176,
                                          [p1, p2, p3, 0.0, 0.0, 0.0, 0.0]))

    def _system_id(self) -> int:
        return int(self._system.get_system_id())

    def arm(self) -> PendingCommand:
        return self._track(_SdkCommand("arm", self._action.arm_async, self._action_result()))

    def takeoff(self, altitude_rel_m: float, altitude_amsl_m: float | None) -> PendingCommand:
        from mavsdk.plugins.action import ActionError

        try:
            self._action.set_takeoff_altitude(float(altitude_rel_m))
        except ActionError as exc:
            log.warning("MAVSDK could not set the takeoff altitude (%s); the vehicle's default applies", exc)
        return self._track(_SdkCommand(f"takeoff to {altitude_rel_m:.1f} m", self._action.takeoff_async,
                                       self._action_result()))

    def set_mode(self, role: str) -> PendingCommand:
        if role in ("hold", "brake"):
            return self.hold(role == "brake")
        if role == "rtl":
            return self._track(_SdkCommand("return to launch", self._action.return_to_launch_async,
                                           self._action_result()))
        if role == "land":
            return self._track(_SdkCommand("land", self._action.land_async, self._action_result()))
        if role == "offboard":
            return self.start_offboard()
        return self.direct_mode(modes.mode_for_role(self.autopilot, role).name)

    def start_offboard(self) -> PendingCommand:
        from mavsdk.plugins.offboard import OffboardResult

        return self._track(_SdkCommand("switch to offboard", self._offboard.start_async, OffboardResult.SUCCESS))

    def hold(self, urgent: bool = False) -> PendingCommand:
        return self._track(_SdkCommand("hold", self._action.hold_async, self._action_result()))
