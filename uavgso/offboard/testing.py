"""Helpers shared by the offboard tests and benchmark: a simulated vehicle standing at a mission's start,
and the setpoints it received, mapped back to the plan's frame."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..mission.items import GeoPoint
from ..sim.fake_autopilot import FakeAutopilot
from ..sim.vehicle import ReceivedSetpoint, SimConfig, SimVehicle, spawn_below_start
from ..spec import MissionSpec
from .frames import LocalFrame, frame_from_vehicle

#: A local origin deliberately away from the plan's home (about 15 m south, 22 m west, 1.5 m higher), so
#: that a flight only succeeds if the ENU -> local NED mapping is right.
OFFSET_ORIGIN = GeoPoint(47.3976, 8.5453, 489.5)


def sim_at_start(spec: MissionSpec, autopilot: str = "px4", *, speedup: float = 5.0,
                 origin: GeoPoint | None = OFFSET_ORIGIN, **fake_options: object) -> tuple[FakeAutopilot, SimVehicle]:
    """A FakeAutopilot with a SimVehicle on the ground below the mission's start (not started)."""
    home = GeoPoint(spec.home.lat_deg, spec.home.lon_deg, spec.home.alt_amsl_m)
    fake = FakeAutopilot(autopilot, home=home, **fake_options)  # type: ignore[arg-type]
    sim = SimVehicle(fake, SimConfig(speedup=speedup, spawn=spawn_below_start(spec), origin=origin))
    return fake, sim


def sim_frame(spec: MissionSpec, sim: SimVehicle) -> LocalFrame:
    """The true mapping of the simulated vehicle (its origin, and its home on the ground)."""
    return frame_from_vehicle(spec.home, sim.origin, sim.state.home)


def received_enu(setpoints: list[ReceivedSetpoint], frame: LocalFrame) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Positions and velocities of received setpoints in the plan's ENU frame."""
    if not setpoints:
        return np.zeros((0, 3)), np.zeros((0, 3))
    pos = np.array([s.position for s in setpoints], dtype=np.float64)
    vel = np.array([s.velocity for s in setpoints], dtype=np.float64)
    return frame.ned_to_enu(pos), frame.vectors_to_enu(vel)


def distinct(setpoints: list[ReceivedSetpoint]) -> list[ReceivedSetpoint]:
    """Drop consecutive repeats of the same setpoint (MAVSDK resends the last one at 20 Hz by itself)."""
    out: list[ReceivedSetpoint] = []
    for s in setpoints:
        if not out or (s.position, s.velocity, s.yaw_rad) != (out[-1].position, out[-1].velocity, out[-1].yaw_rad):
            out.append(s)
    return out
