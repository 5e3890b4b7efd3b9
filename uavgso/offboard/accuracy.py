"""The vehicle's own position accuracy against the mission's safety margin, checked before a flight.

Every check of a flight (corridor, obstacles) uses the vehicle's *estimate* of its position; where it really
is can differ by the estimator's error. On PX4 SIH the estimate wandered up to half a metre from the
simulator's truth, and one flight the estimate said was clear grazed a wall by 3 cm. The safety margin is
what covers that error, so a margin smaller than the accuracy the estimator itself states
(ESTIMATOR_STATUS, which PX4 sends: 0.29 m on the SIH) cannot keep the vehicle clear, and the flight is
refused before arming. ArduPilot sends no ESTIMATOR_STATUS (its EKF reports normalised test ratios only),
so there the check cannot run, and says so.
"""

from __future__ import annotations

import logging

from ..errors import FlightError
from .backend import OffboardBackend

log = logging.getLogger(__name__)


def check_position_accuracy(backend: OffboardBackend, safety_margin_m: float, timeout_s: float = 1.5) -> str:
    """One line for the log; FlightError (exit 7) if the stated accuracy exceeds ``safety_margin_m``."""
    accuracy = backend.position_accuracy(timeout_s)
    if accuracy is None:
        return "position accuracy: not stated by the vehicle (no ESTIMATOR_STATUS), not checked"
    horizontal, vertical = accuracy
    worst = max(horizontal, vertical)
    if not worst <= safety_margin_m:  # NaN (unknown) fails too
        raise FlightError(f"the vehicle states its position only to {horizontal:.2f} m horizontally and "
                          f"{vertical:.2f} m vertically (ESTIMATOR_STATUS), more than the mission's "
                          f"{safety_margin_m:g} m safety margin: its true track could enter the obstacles "
                          "(raise safety_margin_m, or improve the position source)")
    return f"position accuracy: {horizontal:.2f} m horizontal, {vertical:.2f} m vertical (within the margin)"
