"""The vehicle's own motion limits, read from its parameters, and the trajectory limits a flight may use.

A setpoint stream that asks for more than the vehicle's position controller allows is flown late and off
the path: the controller clips its velocity and acceleration targets. So a flight never commands more than
the mission (``vehicle`` keys) and the vehicle both allow. The trajectory's one speed cap applies in every
direction, so it is the smallest of the horizontal, climb and descent limits.

Parameters (PX4 in m/s and m/s^2; ArduPilot in cm/s and cm/s^2):

============== ====================== ======================================
limit          PX4                    ArduPilot (Copter)
============== ====================== ======================================
horizontal     MPC_XY_VEL_MAX         WPNAV_SPEED
climb          MPC_Z_VEL_MAX_UP       WPNAV_SPEED_UP
descent        MPC_Z_VEL_MAX_DN       WPNAV_SPEED_DN
acceleration   MPC_ACC_HOR            WPNAV_ACCEL
jerk           MPC_JERK_AUTO          PSC_JERK_XY (m/s^3)
============== ====================== ======================================

ArduPilot's GUIDED position control uses the WPNAV limits for its own path shaping, so they are the right
bound for streamed setpoints too.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

from ..spec import VehicleSpec

#: (parameter, scale to SI) per limit and autopilot.
PARAMS: dict[str, dict[str, tuple[str, float]]] = {
    "px4": {"horizontal_m_s": ("MPC_XY_VEL_MAX", 1.0), "climb_m_s": ("MPC_Z_VEL_MAX_UP", 1.0),
            "descent_m_s": ("MPC_Z_VEL_MAX_DN", 1.0), "accel_m_s2": ("MPC_ACC_HOR", 1.0),
            "jerk_m_s3": ("MPC_JERK_AUTO", 1.0)},
    "ardupilot": {"horizontal_m_s": ("WPNAV_SPEED", 0.01), "climb_m_s": ("WPNAV_SPEED_UP", 0.01),
                  "descent_m_s": ("WPNAV_SPEED_DN", 0.01), "accel_m_s2": ("WPNAV_ACCEL", 0.01),
                  "jerk_m_s3": ("PSC_JERK_XY", 1.0)},
}


@dataclass(frozen=True, slots=True)
class VehicleLimits:
    """What the vehicle allows (None: not known); ``source`` names the parameters read."""

    horizontal_m_s: float | None = None
    climb_m_s: float | None = None
    descent_m_s: float | None = None
    accel_m_s2: float | None = None
    jerk_m_s3: float | None = None
    source: str = ""

    @property
    def speed_m_s(self) -> float | None:
        """The speed allowed in every direction: the smallest known of the three."""
        known = [v for v in (self.horizontal_m_s, self.climb_m_s, self.descent_m_s) if v is not None]
        return min(known) if known else None

    def describe(self) -> str:
        parts = [f"{name} {value:g}" for name, value in (
            ("horizontal", self.horizontal_m_s), ("climb", self.climb_m_s), ("descent", self.descent_m_s))
            if value is not None]
        text = ", ".join(parts) + " m/s" if parts else "no speed limits"
        if self.accel_m_s2 is not None:
            text += f", acceleration {self.accel_m_s2:g} m/s^2"
        if self.jerk_m_s3 is not None:
            text += f", jerk {self.jerk_m_s3:g} m/s^3"
        return text + (f" ({self.source})" if self.source else "")


def read_limits(autopilot: str, read: Callable[[list[str]], Mapping[str, float]]) -> VehicleLimits:
    """The limits from the vehicle's parameters; ``read`` takes names and returns the values it got."""
    table = PARAMS.get(autopilot)
    if table is None:
        return VehicleLimits()
    values = read([name for name, _ in table.values()])
    limits: dict[str, float] = {}
    for key, (name, scale) in table.items():
        value = values.get(name)
        if value is not None and math.isfinite(value) and value > 0:
            limits[key] = float(value) * scale
    got = [name for name, _ in table.values() if name in values]
    return VehicleLimits(**limits, source=", ".join(got))


def flight_vehicle(vehicle: VehicleSpec, limits: VehicleLimits) -> VehicleSpec:
    """The mission's vehicle limits lowered to what the vehicle allows (cruise never above the cap)."""
    speed = limits.speed_m_s
    cap = min(vehicle.max_speed_m_s, speed) if speed is not None else vehicle.max_speed_m_s
    accel = vehicle.max_accel_m_s2 if limits.accel_m_s2 is None else min(vehicle.max_accel_m_s2, limits.accel_m_s2)
    return vehicle.model_copy(update={"max_speed_m_s": cap, "cruise_speed_m_s": min(vehicle.cruise_speed_m_s, cap),
                                      "max_accel_m_s2": accel})
