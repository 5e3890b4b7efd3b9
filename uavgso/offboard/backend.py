"""The one interface both offboard backends implement, and the plain data they return.

A backend does I/O only: it talks to one vehicle (pymavlink through the project's Connection, or
MAVSDK 4) and reports what it heard. The flight logic (pre-stream, mode switch, watchdog, safe stop)
lives in :mod:`uavgso.offboard.streamer` and is the same for both.

Commands are asynchronous (:class:`PendingCommand`): the streamer must keep streaming setpoints while
it waits for an acknowledgement (PX4 falls out of OFFBOARD about a second after the stream stops).
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from ..errors import FlightError
from ..mission.items import GeoPoint
from .setpoints import Setpoint


@dataclass(frozen=True, slots=True)
class PositionSample:
    """One LOCAL_POSITION_NED: when it arrived (monotonic wall seconds), local NED position and velocity,
    and the vehicle's own timestamp (seconds since its boot) where the backend can see it."""

    wall_s: float
    position_ned_m: tuple[float, float, float]
    velocity_ned_m_s: tuple[float, float, float]
    vehicle_s: float | None = None


@dataclass(frozen=True, slots=True)
class VehicleStatus:
    """The latest the backend heard: mode name (PX4 ``OFFBOARD``/``AUTO.LOITER``..., ArduPilot ``GUIDED``...,
    ``""`` if unknown), armed, when anything was last heard (heartbeat or position, monotonic wall
    seconds; 0 if never) and the latest position."""

    mode: str
    armed: bool
    last_heard_s: float
    position: PositionSample | None


@dataclass(frozen=True, slots=True)
class VehicleGeo:
    """The vehicle's local origin (GPS_GLOBAL_ORIGIN) and home (HOME_POSITION), AMSL altitudes, and home in
    the vehicle's local NED frame (HOME_POSITION x, y, z); None if unknown."""

    origin: GeoPoint | None
    home: GeoPoint | None
    home_local_ned: tuple[float, float, float] | None = None


class PendingCommand:
    """A command on its way: :meth:`poll` is None while waiting, then True (accepted) or False (refused
    or timed out, with :attr:`error` saying why). Backends finish it from their own threads or in poll."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.error: str | None = None
        self._result: bool | None = None
        self._done = threading.Event()

    def poll(self) -> bool | None:
        self._update()
        return self._result

    def _update(self) -> None:
        """Hook for backends that progress a command when polled (resends, reading ACKs)."""

    def finish(self, ok: bool, error: str | None = None) -> None:
        if self._done.is_set():
            return
        self.error = None if ok else (error or f"{self.name} failed")
        self._result = ok
        self._done.set()

    def wait(self, timeout_s: float, step_s: float = 0.01) -> bool:
        """Block (polling) until done; False if refused, or if still pending after ``timeout_s``."""
        deadline = time.monotonic() + timeout_s
        while True:
            result = self.poll()
            if result is not None:
                return result
            if time.monotonic() >= deadline:
                self.finish(False, f"{self.name}: no answer within {timeout_s:g} s")
                return False
            time.sleep(step_s)


class OffboardBackend(Protocol):
    """What the streamer needs from a link to the vehicle."""

    name: str  # "pymavlink" or "mavsdk"
    autopilot: str  # "px4" or "ardupilot", known after open()
    sees_vehicle_time: bool  # whether PositionSample.vehicle_s is filled in

    def open(self) -> None: ...

    def close(self) -> None: ...

    def status(self) -> VehicleStatus: ...

    def drain_positions(self) -> list[PositionSample]:
        """The positions received since the last call, oldest first."""
        ...

    def geo(self, timeout_s: float) -> VehicleGeo: ...

    def position_accuracy(self, timeout_s: float) -> tuple[float, float] | None:
        """The estimator's own statement of its position accuracy, (horizontal, vertical) metres
        (ESTIMATOR_STATUS pos_horiz/vert_accuracy, asked for now), or None if it sends none (ArduPilot)."""
        ...

    def read_params(self, names: list[str], timeout_s: float = 3.0) -> dict[str, float]:
        """The named float parameters the vehicle has (missing ones left out)."""
        ...

    def send_setpoint(self, setpoint: Setpoint) -> None: ...

    def stop_setpoints(self) -> None:
        """Stop every setpoint stream this backend runs (its own resends included)."""
        ...

    def prepare_to_arm(self, mode: str) -> PendingCommand | None:
        """Switch to a mode from which the vehicle can arm and take off, if it is not in one (None: no need)."""
        ...

    def arm(self) -> PendingCommand: ...

    def takeoff(self, altitude_rel_m: float, altitude_amsl_m: float | None) -> PendingCommand:
        """Take off to ``altitude_rel_m`` above the vehicle's home, which is ``altitude_amsl_m`` AMSL (the
        form PX4's MAV_CMD_NAV_TAKEOFF needs; None if unknown)."""
        ...

    def set_mode(self, role: str) -> PendingCommand:
        """Switch to the mode of a role of :mod:`uavgso.autopilot.modes` (hold, brake, mission, rtl, ...)."""
        ...

    def start_offboard(self) -> PendingCommand: ...

    def hold(self, urgent: bool = False) -> PendingCommand:
        """Command position hold (``urgent``: stop as fast as possible, e.g. ArduPilot BRAKE)."""
        ...


def fresh_position(backend: OffboardBackend, timeout_s: float) -> np.ndarray:
    """The vehicle's local NED position (m) once one less than a second old has come, or FlightError."""
    deadline = time.monotonic() + timeout_s
    while True:
        status = backend.status()
        if status.position is not None and time.monotonic() - status.position.wall_s < 1.0:
            return np.asarray(status.position.position_ned_m, dtype=np.float64)
        if time.monotonic() > deadline:
            raise FlightError(f"no LOCAL_POSITION_NED from the vehicle within {timeout_s:g} s "
                              "(does it have a position estimate?)")
        time.sleep(0.02)
