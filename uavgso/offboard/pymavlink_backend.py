"""Offboard through pymavlink, on the project's :class:`~uavgso.link.connection.Connection`.

* Setpoints: SET_POSITION_TARGET_LOCAL_NED, frame MAV_FRAME_LOCAL_NED (1), ``type_mask`` 2496 (0x09C0:
  position + velocity + yaw; acceleration and yaw rate ignored) or 2048 (0x0800: with acceleration),
  the masks MAVSDK sends, which PX4 and ArduPilot both accept. Yaw goes in radians.
* Modes: MAV_CMD_DO_SET_MODE (176) with param1 = custom-mode flag (+ armed flag), PX4 main/sub mode in
  param2/param3 (OFFBOARD = 6; Hold = AUTO 4 / LOITER 3), ArduPilot mode number in param2 (GUIDED 4,
  LOITER 5, BRAKE 17).
* Arm: MAV_CMD_COMPONENT_ARM_DISARM (400) param1 = 1. Takeoff: MAV_CMD_NAV_TAKEOFF (22); PX4 reads
  param7 as an AMSL altitude, ArduPilot as metres above home (and needs GUIDED first). Unused params
  are NaN for PX4 and 0 for ArduPilot, as MAVSDK sends them.
* Every COMMAND_LONG waits for its COMMAND_ACK without blocking (polled by the streamer), is resent
  every ``command_timeout_s`` with ``confirmation`` counting up, and fails after ``command_retries``
  sends or on a refusal, quoting the vehicle's STATUSTEXTs. IN_PROGRESS keeps it waiting.
"""

from __future__ import annotations

import logging
import math
import time
from typing import Any

from ..autopilot import modes
from ..autopilot.mavlink import (MASK_POS_VEL_ACC_YAW, MASK_POS_VEL_YAW, MAV_CMD_COMPONENT_ARM_DISARM,
                                 MAV_CMD_DO_SET_MODE, MAV_CMD_MISSION_START, MAV_CMD_NAV_TAKEOFF,
                                 MAV_CMD_REQUEST_MESSAGE, MAV_FRAME_LOCAL_NED, MAV_MODE_FLAG_SAFETY_ARMED,
                                 MAV_RESULT_ACCEPTED, MAV_RESULT_IN_PROGRESS, MAVLINK_MSG_ID_ESTIMATOR_STATUS,
                                 MAVLINK_MSG_ID_GLOBAL_POSITION_INT, MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN,
                                 MAVLINK_MSG_ID_HOME_POSITION, MAVLINK_MSG_ID_LOCAL_POSITION_NED, result_name)
from ..errors import LinkError
from ..link.connection import Connection, Subscription
from ..mission.items import GeoPoint
from .backend import PendingCommand, PositionSample, VehicleGeo, VehicleStatus
from .setpoints import Setpoint

log = logging.getLogger(__name__)

#: Telemetry a flight needs, asked for at open (ArduPilot streams nothing on a link until asked).
STREAMS_HZ = {MAVLINK_MSG_ID_LOCAL_POSITION_NED: 50.0, MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 10.0}


def type_mask(acceleration: bool) -> int:
    """The SET_POSITION_TARGET_LOCAL_NED type_mask for position + velocity (+ acceleration) + yaw."""
    return MASK_POS_VEL_ACC_YAW if acceleration else MASK_POS_VEL_YAW


def _arrival(msg: Any) -> float:
    """When a message arrived, on the monotonic clock: pymavlink stamps each message with ``time.time()``
    as it parses it (``_timestamp``); we read our queues later, so the drain time would be late."""
    now = time.monotonic()
    stamp = getattr(msg, "_timestamp", None)
    if not isinstance(stamp, float):
        return now
    return now - max(0.0, time.time() - stamp)


class _CommandLong(PendingCommand):
    """A COMMAND_LONG waiting for its COMMAND_ACK (resent on timeout; progressed when polled)."""

    def __init__(self, backend: "PymavlinkBackend", name: str, command: int, params: list[float]) -> None:
        super().__init__(name)
        self._backend = backend
        self._conn = backend.connection
        self._command = command
        self._params = params
        self._sends = 0
        self._mark = self._conn.statustext_count()
        self._sub: Subscription | None = self._conn.subscribe("COMMAND_ACK")
        self._next_send = 0.0
        self._update()

    def _send(self) -> None:
        conn = self._conn
        fields = {f"param{i + 1}": float(v) for i, v in enumerate(self._params)}
        conn.send("command_long", target_system=conn.target_system, target_component=conn.target_component,
                  command=self._command, confirmation=min(self._sends, 255), **fields)
        self._sends += 1
        self._next_send = time.monotonic() + self._backend.command_timeout_s

    def _close(self) -> None:
        if self._sub is not None:
            self._sub.close()
            self._sub = None

    def finish(self, ok: bool, error: str | None = None) -> None:
        super().finish(ok, error)
        self._close()

    def _update(self) -> None:
        sub = self._sub
        if sub is None:
            return
        while True:
            msg = sub.get(0.0)
            if msg is None:
                break
            if int(msg.command) != self._command:
                continue
            target = (getattr(msg, "target_system", 0), getattr(msg, "target_component", 0))
            if target[0] not in (0, self._conn.source_system):
                continue
            result = int(msg.result)
            if result == 0:
                self.finish(True)
                return
            if result == MAV_RESULT_IN_PROGRESS:
                self._next_send = time.monotonic() + self._backend.command_timeout_s
                continue
            self.finish(False, self._refusal(result_name(result)))
            return
        if time.monotonic() >= self._next_send:
            if self._sends >= self._backend.command_retries:
                self.finish(False, self._refusal(f"no COMMAND_ACK after {self._sends} tries"))
                return
            try:
                self._send()
            except LinkError as exc:
                self.finish(False, f"{self.name}: {exc}")

    def _refusal(self, why: str) -> str:
        texts = self._conn.statustexts_since(self._mark)
        said = f" (vehicle says: {'; '.join(texts[-3:])})" if texts else ""
        return f"{self.name} failed: {why}{said}"


class PymavlinkBackend:
    """An :class:`~uavgso.offboard.backend.OffboardBackend` on a Connection (opened here if it is not)."""

    name = "pymavlink"
    sees_vehicle_time = True

    def __init__(self, connection: Connection, *, acceleration: bool = False, command_timeout_s: float = 0.5,
                 command_retries: int = 5) -> None:
        self.connection = connection
        self.acceleration = acceleration
        self.command_timeout_s = command_timeout_s
        self.command_retries = command_retries
        self.autopilot = ""
        self._sub: Subscription | None = None
        self._mode = ""
        self._armed = False
        self._last_heard = 0.0
        self._latest: PositionSample | None = None
        self._new_positions: list[PositionSample] = []
        self._boot = time.monotonic()
        self._streams_asked = 0.0

    # ------------------------------------------------------------------------------------ lifecycle
    def open(self) -> None:
        if not self.connection.is_open or self.connection.target_system == 0:
            self.connection.open()
        self.autopilot = self.connection.autopilot
        self._sub = self.connection.subscribe("HEARTBEAT", "LOCAL_POSITION_NED")
        self.request_streams()
        hb = self.connection.vehicle_heartbeat
        if hb is not None:
            self._on_heartbeat(hb, time.monotonic())

    def request_streams(self) -> None:
        """Ask for the telemetry of :data:`STREAMS_HZ` (again after a while without positions)."""
        for msg_id, rate in STREAMS_HZ.items():
            self.connection.request_stream(msg_id, rate)
        self._streams_asked = time.monotonic()

    def close(self) -> None:
        if self._sub is not None:
            self._sub.close()
            self._sub = None
        self.connection.close()

    # ------------------------------------------------------------------------------------ telemetry
    def _on_heartbeat(self, msg: Any, now: float) -> None:
        self._mode = modes.mode_from_heartbeat(self.autopilot, int(msg.custom_mode))
        self._armed = bool(int(msg.base_mode) & MAV_MODE_FLAG_SAFETY_ARMED)
        self._last_heard = now

    def _pump(self) -> None:
        sub = self._sub
        if sub is None:
            return
        while True:
            msg = sub.get(0.0)
            if msg is None:
                return
            now = _arrival(msg)
            if msg.get_type() == "HEARTBEAT":
                self._on_heartbeat(msg, now)
                continue
            sample = PositionSample(now, (float(msg.x), float(msg.y), float(msg.z)),
                                    (float(msg.vx), float(msg.vy), float(msg.vz)), int(msg.time_boot_ms) / 1000.0)
            self._latest = sample
            self._new_positions.append(sample)
            self._last_heard = now

    def status(self) -> VehicleStatus:
        self._pump()
        now = time.monotonic()
        stale = self._latest is None or now - self._latest.wall_s > 0.5
        if stale and self._sub is not None and now - self._streams_asked > 1.0:
            self.request_streams()  # the first request may be lost, or sent before the vehicle was ready
        return VehicleStatus(self._mode, self._armed, self._last_heard, self._latest)

    def drain_positions(self) -> list[PositionSample]:
        self._pump()
        out, self._new_positions = self._new_positions, []
        return out

    def geo(self, timeout_s: float) -> VehicleGeo:
        """GPS_GLOBAL_ORIGIN and a fresh HOME_POSITION, each asked for with MAV_CMD_REQUEST_MESSAGE."""
        conn = self.connection
        origin = home = home_local = None
        deadline = time.monotonic() + timeout_s
        next_ask = 0.0
        with conn.subscribe("GPS_GLOBAL_ORIGIN", "HOME_POSITION") as sub:
            while (origin is None or home is None) and time.monotonic() < deadline:
                if time.monotonic() >= next_ask:
                    for msg_id, have in ((MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN, origin), (MAVLINK_MSG_ID_HOME_POSITION, home)):
                        if have is None:
                            conn.send("command_long", target_system=conn.target_system,
                                      target_component=conn.target_component, command=MAV_CMD_REQUEST_MESSAGE,
                                      confirmation=0, param1=float(msg_id), param2=0.0, param3=0.0, param4=0.0,
                                      param5=0.0, param6=0.0, param7=0.0)
                    next_ask = time.monotonic() + 0.5
                msg = sub.get(min(0.1, max(0.0, deadline - time.monotonic())))
                if msg is None:
                    continue
                point = GeoPoint(msg.latitude / 1e7, msg.longitude / 1e7, msg.altitude / 1000.0)
                if msg.get_type() == "GPS_GLOBAL_ORIGIN":
                    origin = point
                else:
                    home, home_local = point, (float(msg.x), float(msg.y), float(msg.z))
        return VehicleGeo(origin, home, home_local)

    def position_accuracy(self, timeout_s: float) -> tuple[float, float] | None:
        conn = self.connection
        deadline = time.monotonic() + timeout_s
        next_ask = 0.0
        with conn.subscribe("ESTIMATOR_STATUS", "COMMAND_ACK") as sub:
            while time.monotonic() < deadline:
                if time.monotonic() >= next_ask:
                    conn.send("command_long", target_system=conn.target_system,
                              target_component=conn.target_component, command=MAV_CMD_REQUEST_MESSAGE,
                              confirmation=0, param1=float(MAVLINK_MSG_ID_ESTIMATOR_STATUS), param2=0.0, param3=0.0,
                              param4=0.0, param5=0.0, param6=0.0, param7=0.0)
                    next_ask = time.monotonic() + 0.5
                msg = sub.get(min(0.1, max(0.0, deadline - time.monotonic())))
                if msg is None:
                    continue
                if msg.get_type() == "ESTIMATOR_STATUS":
                    return float(msg.pos_horiz_accuracy), float(msg.pos_vert_accuracy)
                if int(msg.command) == MAV_CMD_REQUEST_MESSAGE and int(msg.result) not in (MAV_RESULT_ACCEPTED, MAV_RESULT_IN_PROGRESS):
                    return None  # the vehicle does not send it
        return None

    def read_params(self, names: list[str], timeout_s: float = 3.0) -> dict[str, float]:
        """The named parameters' values (PARAM_REQUEST_READ, asked again every 0.5 s); missing ones are left out.
        Every parameter named here is a float (PX4 encodes integers bytewise, so they would not read)."""
        conn = self.connection
        values: dict[str, float] = {}
        deadline = time.monotonic() + timeout_s
        next_ask = 0.0
        with conn.subscribe("PARAM_VALUE") as sub:
            while len(values) < len(names) and time.monotonic() < deadline:
                if time.monotonic() >= next_ask:
                    for name in names:
                        if name not in values:
                            conn.send("param_request_read", target_system=conn.target_system,
                                      target_component=conn.target_component, param_id=name.encode(),
                                      param_index=-1)
                    next_ask = time.monotonic() + 0.5
                msg = sub.get(min(0.1, max(0.0, deadline - time.monotonic())))
                if msg is None:
                    continue
                name = msg.param_id.decode() if isinstance(msg.param_id, bytes) else str(msg.param_id)
                name = name.rstrip("\x00")
                if name in names:
                    values[name] = float(msg.param_value)
        return values

    # ------------------------------------------------------------------------------------ setpoints
    def send_setpoint(self, setpoint: Setpoint) -> None:
        conn = self.connection
        (x, y, z), (vx, vy, vz) = setpoint.position_ned_m, setpoint.velocity_ned_m_s
        acc = setpoint.acceleration_ned_m_s2
        with_acc = self.acceleration and acc is not None
        ax, ay, az = acc if with_acc else (0.0, 0.0, 0.0)
        conn.send("set_position_target_local_ned",
                  time_boot_ms=int((time.monotonic() - self._boot) * 1000) & 0xFFFFFFFF,
                  target_system=conn.target_system, target_component=conn.target_component,
                  coordinate_frame=MAV_FRAME_LOCAL_NED, type_mask=type_mask(with_acc), x=x, y=y, z=z,
                  vx=vx, vy=vy, vz=vz, afx=ax, afy=ay, afz=az, yaw=math.radians(setpoint.yaw_deg), yaw_rate=0.0)

    def stop_setpoints(self) -> None:
        """Nothing to stop: pymavlink sends only what the streamer sends."""

    # ------------------------------------------------------------------------------------ commands
    def command(self, name: str, command: int, *params: float) -> PendingCommand:
        """Send COMMAND_LONG ``command`` with ``params`` (padded with the autopilot's "unused" value)."""
        unused = math.nan if self.autopilot == "px4" else 0.0
        values = [float(p) for p in params] + [unused] * (7 - len(params))
        return _CommandLong(self, name, command, values)

    def prepare_to_arm(self, mode: str) -> PendingCommand | None:
        if not modes.needs_mode_before_arming(self.autopilot, mode):
            return None
        return self.set_mode("offboard" if self.autopilot == "ardupilot" else "hold")

    def arm(self) -> PendingCommand:
        return self.command("arm", MAV_CMD_COMPONENT_ARM_DISARM, 1.0)

    def takeoff(self, altitude_rel_m: float, altitude_amsl_m: float | None) -> PendingCommand:
        name = f"takeoff to {altitude_rel_m:.1f} m"
        if self.autopilot == "px4":  # param7 is AMSL; NaN elsewhere: current position, current yaw
            if altitude_amsl_m is None:
                raise LinkError("a PX4 takeoff needs an AMSL altitude (GPS_GLOBAL_ORIGIN or HOME_POSITION), "
                                "which never came")
            return self.command(name, MAV_CMD_NAV_TAKEOFF, *[math.nan] * 6, altitude_amsl_m)
        return self.command(name, MAV_CMD_NAV_TAKEOFF, *[0.0] * 6, altitude_rel_m)  # ArduPilot: above home

    def set_mode(self, role: str) -> PendingCommand:
        mode = modes.mode_for_role(self.autopilot, role)
        return self.set_named_mode(mode.name)

    def set_named_mode(self, name: str) -> PendingCommand:
        mode = modes.flight_mode(self.autopilot, name)
        p1, p2, p3 = mode.set_mode_params(self._armed)
        return self.command(f"switch to {mode.name}", MAV_CMD_DO_SET_MODE, p1, p2, p3)

    def start_offboard(self) -> PendingCommand:
        return self.set_mode("offboard")

    def hold(self, urgent: bool = False) -> PendingCommand:
        return self.set_mode("brake" if urgent else "hold")

    def mission_start(self) -> PendingCommand:
        """MAV_CMD_MISSION_START from the first item to the last (0, 0)."""
        return self.command("mission start", MAV_CMD_MISSION_START, 0.0, 0.0)
