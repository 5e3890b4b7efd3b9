"""Compare a mission list as uploaded with the list read back from the vehicle.

Each uploaded item is first put in the form the autopilot stores it (``AutopilotProfile.stored``,
documented with the measurements in :mod:`uavgso.autopilot.profiles`: frame ids, ArduPilot's centimetre
altitudes, whole-number and dropped params, NaN read back as 0), and only that. Then integer fields
(frame, command, autocontinue, x, y, mission_type) must be equal; float fields (param1..4, z) must be
equal once both are rounded to float32, the wire type (with a relative tolerance of 1e-6, far below
any storage step); NaN equals NaN; ``current`` is not compared (the vehicle marks its active item);
the ArduPilot home item at seq 0 is skipped, since ArduPilot replaces it with the actual home. So a
wrong latitude, command or altitude (by more than the autopilot's own rounding) is still a mismatch.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..autopilot.profiles import AutopilotProfile
from ..mission.items import MissionItem

INT_FIELDS = ("frame", "command", "autocontinue", "x", "y", "mission_type")
FLOAT_FIELDS = ("param1", "param2", "param3", "param4", "z")
REL_TOL = 1e-6


@dataclass(frozen=True, slots=True)
class FieldDiff:
    """One difference: ``seq`` None means the item count itself differs; ``expected`` is what the
    autopilot should have stored for ``sent``, when that is not ``sent`` itself."""

    seq: int | None
    field: str
    sent: object
    received: object
    expected: object = None

    def __str__(self) -> str:
        if self.seq is None:
            return f"{self.sent} items uploaded but {self.received} read back"
        stored = "" if self.expected is None else f" (stored as {self.expected!r})"
        return f"item {self.seq} {self.field}: sent {self.sent!r}{stored}, read back {self.received!r}"


def _f32(value: float) -> float:
    return float(np.float32(value))


def same_float(a: float, b: float) -> bool:
    """Equal as float32 (within REL_TOL), with NaN equal to NaN."""
    a32, b32 = _f32(a), _f32(b)
    if math.isnan(a32) or math.isnan(b32):
        return math.isnan(a32) and math.isnan(b32)
    return a32 == b32 or math.isclose(a32, b32, rel_tol=REL_TOL)


def _diff(seq: int, name: str, sent: object, expected: object, received: object) -> FieldDiff:
    same = sent == expected or (isinstance(sent, float) and same_float(sent, expected))  # type: ignore[arg-type]
    return FieldDiff(seq, name, sent, received, None if same else expected)


def diff_items(sent: Sequence[MissionItem], received: Sequence[MissionItem], *, skip_home: bool = False,
               profile: AutopilotProfile | None = None) -> list[FieldDiff]:
    """Every difference between two lists, count first; ``skip_home`` leaves seq 0 out (ArduPilot).

    With ``profile``, each sent item is compared in the form that autopilot stores it.
    """
    diffs: list[FieldDiff] = []
    if len(sent) != len(received):
        diffs.append(FieldDiff(None, "count", len(sent), len(received)))
    for index, (a, b) in enumerate(zip(sent, received)):
        if skip_home and index == 0:
            continue
        want = profile.stored(a) if profile is not None else a
        for name in INT_FIELDS:
            if int(getattr(want, name)) != int(getattr(b, name)):
                diffs.append(_diff(index, name, int(getattr(a, name)), int(getattr(want, name)), int(getattr(b, name))))
        for name in FLOAT_FIELDS:
            if not same_float(getattr(want, name), getattr(b, name)):
                diffs.append(_diff(index, name, float(getattr(a, name)), float(getattr(want, name)),
                                   float(getattr(b, name))))
    return diffs


def summarize(diffs: Sequence[FieldDiff], limit: int = 3) -> str:
    """The first ``limit`` differences in one line, and how many more there are."""
    text = "; ".join(str(d) for d in diffs[:limit])
    if len(diffs) > limit:
        text += f"; and {len(diffs) - limit} more"
    return text
