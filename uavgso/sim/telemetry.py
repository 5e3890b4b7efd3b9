"""What the simulated vehicle reports, and the frame it reports in.

LOCAL_POSITION_NED and GLOBAL_POSITION_INT (the *estimate*, at ``telemetry_hz``), GPS_GLOBAL_ORIGIN
(at 1 Hz, unless the vehicle has no global origin), and, on MAV_CMD_REQUEST_MESSAGE, any of those and
ESTIMATOR_STATUS with the stated position accuracy. Positions are in the vehicle's local NED frame about
its origin (:class:`OriginFrame`), as PX4's and ArduPilot's EKF origin.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..autopilot import mavlink as c
from ..geo import enu_to_geodetic, enu_to_ned, geodetic_to_enu, ned_to_enu
from ..link.endpoint import Message
from ..mission.items import GeoPoint
from ..spec import Home
from .config import SimConfig
from .dynamics import Multicopter, Vec
from .vehicle_state import VehicleState


class OriginFrame:
    """Geodetic (AMSL altitude) <-> the vehicle's local NED about ``origin`` (D = origin altitude - altitude)."""

    def __init__(self, origin: GeoPoint) -> None:
        self.origin = origin
        self._home = Home(lat_deg=origin.lat_deg, lon_deg=origin.lon_deg, alt_amsl_m=origin.alt_m)

    def to_ned(self, lat_deg: float, lon_deg: float, alt_amsl_m: float) -> Vec:
        n, e, d = enu_to_ned(geodetic_to_enu(lat_deg, lon_deg, alt_amsl_m - self.origin.alt_m, self._home))[0]
        return float(n), float(e), float(d)

    def to_geodetic(self, ned: Vec) -> tuple[float, float, float]:
        lat, lon, alt = enu_to_geodetic(ned_to_enu(np.asarray(ned, dtype=np.float64)), self._home)
        return float(lat[0]), float(lon[0]), float(alt[0]) + self.origin.alt_m


class Telemetry:
    """The vehicle's reports, sent through ``send`` (the fake's fault gate); ``catch_up`` brings the
    physics to the present first, so that a report says where the vehicle is now."""

    def __init__(self, send: Callable[..., None], state: VehicleState, config: SimConfig, physics: Multicopter,
                 frame: OriginFrame, catch_up: Callable[[], None]) -> None:
        self._send = send
        self.state = state
        self.config = config
        self.physics = physics
        self.frame = frame
        self._catch_up = catch_up

    def send_position(self) -> None:
        """LOCAL_POSITION_NED and GLOBAL_POSITION_INT of the estimate."""
        self._catch_up()
        p = self.physics
        (x, y, z), (vx, vy, vz) = p.est_position, p.est_velocity
        t_ms = self.state.time_boot_ms()
        self._send("local_position_ned", time_boot_ms=t_ms, x=x, y=y, z=z, vx=vx, vy=vy, vz=vz)
        lat, lon, alt = self.frame.to_geodetic((x, y, z))
        heading = round((p.yaw_deg % 360.0) * 100) % 36000
        self._send("global_position_int", time_boot_ms=t_ms, lat=round(lat * 1e7), lon=round(lon * 1e7),
                   alt=round(alt * 1000), relative_alt=round((alt - self.state.home.alt_m) * 1000),
                   vx=round(vx * 100), vy=round(vy * 100), vz=round(vz * 100), hdg=heading)

    def send_origin(self) -> None:
        o = self.frame.origin
        self._send("gps_global_origin", latitude=round(o.lat_deg * 1e7), longitude=round(o.lon_deg * 1e7),
                   altitude=round(o.alt_m * 1000), time_usec=self.state.time_boot_ms() * 1000)

    def on_request_message(self, msg: Message, fallback: Callable[[Message], int] | None) -> int:
        """MAV_CMD_REQUEST_MESSAGE for what the vehicle reports; other messages go to ``fallback`` (the fake's)."""
        wanted = int(msg.param1)
        if wanted == c.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN:
            if not self.config.global_origin:
                return c.MAV_RESULT_FAILED  # PX4 without a global origin fails the request
            self.send_origin()
        elif wanted == c.MAVLINK_MSG_ID_ESTIMATOR_STATUS and self.config.stated_accuracy_m is not None:
            a = float(self.config.stated_accuracy_m)
            self._send("estimator_status", time_usec=self.state.time_boot_ms() * 1000, flags=0, vel_ratio=0.0,
                       pos_horiz_ratio=0.0, pos_vert_ratio=0.0, mag_ratio=0.0, hagl_ratio=0.0, tas_ratio=0.0,
                       pos_horiz_accuracy=a, pos_vert_accuracy=a)
        elif wanted in (c.MAVLINK_MSG_ID_LOCAL_POSITION_NED, c.MAVLINK_MSG_ID_GLOBAL_POSITION_INT):
            self.send_position()
        elif fallback is not None:
            return fallback(msg)
        else:
            return c.MAV_RESULT_UNSUPPORTED
        return c.MAV_RESULT_ACCEPTED
