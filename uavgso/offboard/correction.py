"""A slow outer loop that removes the vehicle's persistent offset from the planned trajectory.

Measured on PX4 SITL (SIH quad, default gains) with position, velocity and acceleration feed-forward: the
vehicle's own position estimate trails the setpoints by 0.3-0.35 s at 2 m/s and wanders 0.3-0.5 m from
a fixed hover setpoint for seconds at a time, because its velocity estimate disagrees with the derivative
of its position estimate and the position loop's gain (MPC_XY_P 0.95) is too low to fight that. Both are
slow errors in the vehicle's *own* frame, so a ground station can remove them: it integrates the error
between where the trajectory was when a position was measured and that position, and adds the integral
to every setpoint (an integral term around the autopilot's position loop, as a trim). On that vehicle
it took the flown track's distance from a straight line from RMS 0.52 to 0.30 m (max 0.94 to 0.6 m).
Only the error *across* the path is integrated while the reference moves (the streamer projects it):
integrating the lag along the path as well winds the offset up and overshoots every stop by half a metre.

The offset is bounded (``limit_m``) and decays when no fresh position comes, so a stale or lost
telemetry stream can never make it run away; the corridor check watches the vehicle, not the setpoint.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class CorrectionOptions:
    """``gain_per_s`` the integral gain (0 turns it off), ``proportional`` a gain on the current error (0:
    none; it adds to the autopilot's own position gain), ``limit_m`` the largest offset."""

    gain_per_s: float = 0.6
    limit_m: float = 0.5
    proportional: float = 0.0

    def __post_init__(self) -> None:
        for name in ("gain_per_s", "limit_m", "proportional"):
            value = getattr(self, name)
            if not (value >= 0 and math.isfinite(value)):
                raise ValueError(f"{name} must be a finite number >= 0, got {value}")

    @property
    def enabled(self) -> bool:
        return (self.gain_per_s > 0 or self.proportional > 0) and self.limit_m > 0


class TrackingCorrection:
    """The offset (local NED metres) added to setpoint positions: integral plus proportional, bounded."""

    def __init__(self, options: CorrectionOptions = CorrectionOptions()) -> None:
        self.options = options
        self.offset = np.zeros(3)
        self._integral = np.zeros(3)
        self._last_s: float | None = None

    def update(self, error_ned: ArrayLike | None, now_s: float) -> FloatArray:
        """Integrate ``error_ned`` (reference minus measured position; None: no fresh position, the integral
        decays and the proportional part is dropped) over the vehicle seconds since the last update;
        returns the offset."""
        dt = 0.0 if self._last_s is None else min(max(now_s - self._last_s, 0.0), 0.2)
        self._last_s = now_s
        opts = self.options
        if not opts.enabled:
            return self.offset
        if error_ned is None:
            self._integral *= math.exp(-dt)  # forget within about a second without telemetry
            self.offset = self._integral.copy()
            return self.offset
        error = np.asarray(error_ned, dtype=np.float64)
        self._integral = _bounded(self._integral + opts.gain_per_s * dt * error, opts.limit_m)
        self.offset = _bounded(self._integral + opts.proportional * error, opts.limit_m)
        return self.offset


def _bounded(vector: FloatArray, limit: float) -> FloatArray:
    norm = float(np.linalg.norm(vector))
    return vector * (limit / norm) if norm > limit else vector
