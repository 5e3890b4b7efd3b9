"""The vehicle's own motion limits, read from its parameters, and the trajectory limits a flight may use.

A setpoint stream that asks for more than the vehicle's position controller allows is flown late and off
the path: the controller clips its velocity and acceleration targets. So a flight never commands more than
the mission (``vehicle`` keys) and the vehicle both allow. The trajectory's one speed cap applies in every
direction, so it is the smallest of the horizontal, climb and descent limits.

The parameters each limit is read from, per autopilot, are in :data:`uavgso.autopilot.params.MOTION_LIMITS`.
Like the speed, the trajectory's one acceleration cap is the smallest of the horizontal and vertical
limits. ArduPilot's GUIDED position control shapes its own path with the WP limits, so they are the right bound
for streamed setpoints too. Seen on ArduCopter 4.8-dev SITL: WP_SPD 10, WP_SPD_UP 2.5, WP_SPD_DN 1.5,
WP_ACC 2.5, WP_ACC_Z 1, PSC_JERK_NE 5; on PX4 main SIH: 12, 3, 1.5, 3 (up 4, down 3), MPC_JERK_AUTO 4.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

from ..autopilot.params import MOTION_LIMITS
from ..spec import VehicleSpec


@dataclass(frozen=True, slots=True)
class VehicleLimits:
    """What the vehicle allows (None: not known); ``source`` names the parameters read."""

    horizontal_m_s: float | None = None
    climb_m_s: float | None = None
    descent_m_s: float | None = None
    accel_m_s2: float | None = None
    accel_up_m_s2: float | None = None
    accel_down_m_s2: float | None = None
    jerk_m_s3: float | None = None
    source: str = ""

    @property
    def speed_m_s(self) -> float | None:
        """The speed allowed in every direction: the smallest known of the three."""
        known = [v for v in (self.horizontal_m_s, self.climb_m_s, self.descent_m_s) if v is not None]
        return min(known) if known else None

    @property
    def any_accel_m_s2(self) -> float | None:
        """The acceleration allowed in every direction: the smallest known."""
        known = [v for v in (self.accel_m_s2, self.accel_up_m_s2, self.accel_down_m_s2) if v is not None]
        return min(known) if known else None

    def describe(self) -> str:
        parts = [f"{name} {value:g}" for name, value in (
            ("horizontal", self.horizontal_m_s), ("climb", self.climb_m_s), ("descent", self.descent_m_s))
            if value is not None]
        text = ", ".join(parts) + " m/s" if parts else "no speed limits"
        if self.accel_m_s2 is not None:
            text += f", acceleration {self.accel_m_s2:g} m/s^2"
        if self.accel_up_m_s2 is not None or self.accel_down_m_s2 is not None:
            text += f" (vertical up {self.accel_up_m_s2}, down {self.accel_down_m_s2})"
        if self.jerk_m_s3 is not None:
            text += f", jerk {self.jerk_m_s3:g} m/s^3"
        return text + (f" ({self.source})" if self.source else "")


def read_limits(autopilot: str, read: Callable[[list[str]], Mapping[str, float]]) -> VehicleLimits:
    """The limits from the vehicle's parameters; ``read`` takes names and returns the values it got."""
    table = MOTION_LIMITS.get(autopilot)
    if table is None:
        return VehicleLimits()
    limits: dict[str, float] = {}
    used: dict[str, None] = {}
    # Round k asks for the k-th candidate of every limit still unknown: a vehicle answers its own names at
    # once, while a name it lacks costs a timeout, so alternatives are asked for only when needed.
    for rank in range(max(len(candidates) for candidates in table.values())):
        wanted = {key: candidates[rank] for key, candidates in table.items()
                  if key not in limits and rank < len(candidates)}
        if not wanted:
            break
        values = read(sorted({name for name, _ in wanted.values()}))
        for key, (name, scale) in wanted.items():
            value = values.get(name)
            if value is not None and math.isfinite(value) and value > 0:
                limits[key] = float(value) * scale
                used[name] = None
    return VehicleLimits(**limits, source=", ".join(used))


def flight_vehicle(vehicle: VehicleSpec, limits: VehicleLimits) -> VehicleSpec:
    """The mission's vehicle limits lowered to what the vehicle allows (cruise never above the cap; the jerk,
    climb and descent limits, which only the smooth trajectory is held to, each to the vehicle's own)."""
    speed = limits.speed_m_s
    cap = min(vehicle.max_speed_m_s, speed) if speed is not None else vehicle.max_speed_m_s
    known = limits.any_accel_m_s2

    def lowered(value: float, own: float | None) -> float:
        return value if own is None else min(value, own)

    return vehicle.model_copy(update={
        "max_speed_m_s": cap, "cruise_speed_m_s": min(vehicle.cruise_speed_m_s, cap),
        "max_accel_m_s2": lowered(vehicle.max_accel_m_s2, known),
        "max_jerk_m_s3": lowered(vehicle.max_jerk_m_s3, limits.jerk_m_s3),
        "max_climb_m_s": lowered(vehicle.max_climb_m_s, limits.climb_m_s),
        "max_descent_m_s": lowered(vehicle.max_descent_m_s, limits.descent_m_s)})
