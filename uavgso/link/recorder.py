"""An independent witness of a flight: positions recorded on a second MAVLink link.

The flight's own report is built from what its link heard; tests and benchmarks check it against this
recorder, which shares nothing with the flight but the vehicle. It asks for the streams itself (ArduPilot
streams nothing until asked) and maps each fix to the plan's ENU frame: latitude/longitude around the
plan's home, height = altitude (AMSL) above the ground the vehicle stood on before it took off (the median
altitude of the fixes in the 2 s before liftoff; start the recorder before takeoff). Two kinds of source:

* ``GLOBAL_POSITION_INT``: the vehicle's own estimate (what its controller flies by). Neither HOME_POSITION
  nor ``relative_alt`` serves for heights: on PX4 SIH the home altitude jumped by up to 1.6 m within seconds
  on the ground and sat 0.6-1 m off the ``alt`` of the vehicle standing there, and ``relative_alt`` jumped
  with it, while ``alt`` and the local position stayed smooth (its estimate drifts while it stands, hence
  the ground just before liftoff).
* the simulator's **truth**, where a SITL sends it: ``HIL_STATE_QUATERNION`` from PX4 SIH and ``SIM_STATE``
  from ArduPilot SITL, where the vehicle really is. The estimate wanders from it (PX4 SIH: up to half a
  metre), so only the truth says whether what was flown stayed clear of the obstacles.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..geo import geodetic_to_enu
from ..spec import Home
from .connection import Connection

FloatArray = NDArray[np.float64]

#: Position messages the recorder knows: MAVLink id, and (lat degE7, lon degE7, alt mm AMSL) of a message.
SOURCES = {
    "GLOBAL_POSITION_INT": (33, lambda m: (m.lat, m.lon, m.alt)),
    "HIL_STATE_QUATERNION": (115, lambda m: (m.lat, m.lon, m.alt)),  # PX4 SIH: the simulator's truth
    "SIM_STATE": (108, lambda m: (m.lat_int, m.lon_int, round(m.alt * 1000))),  # ArduPilot SITL: the truth
}
#: The truth sources: a SITL sends one of them (the other never comes).
TRUTH = ("HIL_STATE_QUATERNION", "SIM_STATE")
_LIFTOFF_MM = 500  # a fix this far above the first ones is off the ground


@dataclass(frozen=True)
class RecordedTrack:
    """Fixes in arrival order: monotonic wall seconds and plan-ENU positions (N, 3)."""

    wall_s: FloatArray
    enu: FloatArray

    def __len__(self) -> int:
        return len(self.wall_s)

    def between(self, start_s: float, end_s: float) -> "RecordedTrack":
        keep = (self.wall_s >= start_s) & (self.wall_s <= end_s)
        return RecordedTrack(self.wall_s[keep], self.enu[keep])


class TrackRecorder:
    """Record ``sources`` (names in :data:`SOURCES`; default the estimate, GLOBAL_POSITION_INT) from ``conn``
    (not yet opened) at ``rate_hz`` until :meth:`stop`."""

    def __init__(self, conn: Connection, home: Home, rate_hz: float = 10.0, ground_fixes: int = 10,
                 sources: tuple[str, ...] = ("GLOBAL_POSITION_INT",)) -> None:
        unknown = set(sources) - set(SOURCES)
        if unknown or not sources:
            raise ValueError(f"unknown position sources {sorted(unknown)} (known: {sorted(SOURCES)})")
        self.conn = conn
        self.home = home
        self.rate_hz = rate_hz
        self.ground_fixes = ground_fixes
        self.sources = tuple(sources)
        self._rows: dict[str, list[tuple[float, int, int, int]]] = {name: [] for name in self.sources}
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> "TrackRecorder":
        self.conn.open()
        self._ask()
        self._thread = threading.Thread(target=self._run, name="uavgso-recorder", daemon=True)
        self._thread.start()
        return self

    def _ask(self) -> None:
        for name in self.sources:
            self.conn.request_stream(SOURCES[name][0], self.rate_hz)

    def _run(self) -> None:
        with self.conn.subscribe(*self.sources) as sub:
            heard = time.monotonic()
            while not self._stop.is_set():
                msg = sub.get(0.2)
                if msg is not None:
                    kind = msg.get_type()
                    self._rows[kind].append((time.monotonic(), *SOURCES[kind][1](msg)))
                    heard = time.monotonic()
                elif time.monotonic() - heard > 2.0:  # a lost request, or a vehicle that reset its streams
                    self._ask()
                    heard = time.monotonic()

    def track(self, source: str | None = None) -> RecordedTrack:
        """What was recorded so far from ``source`` (default: the first of :attr:`sources`)."""
        rows = np.array(self._rows[source or self.sources[0]], dtype=np.float64).reshape(-1, 4)
        if not len(rows):
            return RecordedTrack(np.zeros(0), np.zeros((0, 3)))
        height = (rows[:, 3] - self._ground_alt_mm(rows)) / 1e3
        enu = geodetic_to_enu(rows[:, 1] / 1e7, rows[:, 2] / 1e7, height, self.home)
        enu[:, 2] = height
        return RecordedTrack(rows[:, 0], enu)

    def _ground_alt_mm(self, rows: FloatArray) -> float:
        """The ``alt`` of the ground: the fixes of the 2 s before the first one ``_LIFTOFF_MM`` above the
        first ``ground_fixes`` (all of those if it never took off)."""
        first = float(np.median(rows[:self.ground_fixes, 3]))
        up = np.flatnonzero(rows[:, 3] - first > _LIFTOFF_MM)
        if not len(up):
            return first
        before = (rows[:, 0] < rows[up[0], 0] - 0.3) & (rows[:, 0] >= rows[up[0], 0] - 2.3)
        return float(np.median(rows[before, 3])) if before.any() else first

    def truth(self) -> RecordedTrack | None:
        """The simulator's truth, if one of :data:`TRUTH` was recorded and came."""
        for name in TRUTH:
            if name in self._rows and self._rows[name]:
                return self.track(name)
        return None

    def stop(self) -> RecordedTrack:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self.conn.close()
        return self.track()

    def __enter__(self) -> "TrackRecorder":
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
