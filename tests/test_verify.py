"""Verification's per-autopilot normalisation (``AutopilotProfile.stored``), without a link.

The cases are what PX4 main (SIH) and ArduCopter 4.8-dev SITL returned for the items sent (measured
with tests/sitl, which checks the same model against the real autopilots). Each normalisation is
allowed, and nothing more: a wrong latitude, command or altitude beyond the storage step still fails.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from uavgso.link.verify import diff_items
from uavgso.mission.items import MavCmd, MavFrame, MissionItem, MissionType
from uavgso.autopilot.profiles import (ARDUPILOT, PX4, ardupilot_alt_cm, ardupilot_alt_from_cm, ardupilot_wire_alt,
                                     profile_for)

LAT, LON = 473977420, 85455940
NAN = math.nan


def item(command: int, frame: int, p: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0), z: float = 5.0,
         **fields) -> MissionItem:
    return MissionItem(seq=1, frame=frame, command=command, param1=p[0], param2=p[1], param3=p[2], param4=p[3],
                       x=fields.pop("x", LAT), y=fields.pop("y", LON), z=z, **fields)


def f32(value: float) -> float:
    return float(np.float32(value))


# sent -> what ArduCopter 4.8-dev SITL read back
ARDUPILOT_CASES = [
    (item(22, 6, (0.0, 0.0, 0.0, NAN), 1.000001255013899, current=1), item(22, 3, z=1.0, current=1)),
    (item(22, 3, (3.7, 1.5, 2.5, 45.0), 0.53), item(22, 3, (3.0, 0.0, 0.0, 0.0), f32(0.52))),
    (item(16, 6, (2.7, 0.5, 1.5, NAN), 2.07), item(16, 3, (2.0, 0.0, 0.0, 0.0), f32(2.07))),
    (item(16, 5, (0.0, 2.0, 0.0, 90.0), 500.123), item(16, 0, z=f32(500.12))),
    (item(16, 11, (0.0, 0.0, 0.0, NAN), 5.555), item(16, 10, z=f32(5.55))),
    (item(16, 6, (7.9, 0.0, 0.0, NAN), -0.53), item(16, 3, (7.0, 0.0, 0.0, 0.0), f32(-0.52))),
    (item(178, 2, (1.0, 2.345, -2.0, 7.0), 13.0, x=11, y=12),
     item(178, 0, (1.0, f32(2.345), -2.0, 0.0), 0.0, x=0, y=0)),
    (item(19, 6, (5.6, 3.3, 0.0, 0.0), 3.0), item(19, 3, (5.0, 0.0, 1.0, 0.0), 3.0)),
    (item(21, 6, (0.0, 0.0, 0.0, NAN), 0.0), item(21, 3, (0.0, 0.0, 0.0, 1.0), 0.0)),
    (item(21, 6, (2.5, 1.0, 0.0, -3.0), 0.001), item(21, 3, (2.0, 0.0, 0.0, -1.0), 0.0)),
    (item(17, 3, (0.0, 0.0, -2.5, NAN), 4.0, autocontinue=0), item(17, 3, (0.0, 0.0, -2.0, 0.0), 4.0)),
    (item(20, 2), item(20, 0, z=0.0, x=0, y=0)),
    (item(5002, 6, (3.0, 1.5, 2.5, 3.5), 7.5, autocontinue=1, mission_type=MissionType.FENCE),
     item(5002, 0, (3.0, 0.0, 0.0, 0.0), 0.0, autocontinue=0, mission_type=MissionType.FENCE)),
    (item(5003, 3, (30.77, 1.0, 2.0, 3.0), 5.0, mission_type=MissionType.FENCE),
     item(5003, 0, (f32(30.77), 0.0, 0.0, 0.0), 0.0, autocontinue=0, mission_type=MissionType.FENCE)),
    (item(5100, 6, (1.0, 2.0, 3.0, 4.0), 15.77, mission_type=MissionType.RALLY),
     item(5100, 3, z=15.0, autocontinue=0, mission_type=MissionType.RALLY)),
    (item(5100, 0, z=-3.7, mission_type=MissionType.RALLY), item(5100, 0, z=-3.0, autocontinue=0,
                                                                 mission_type=MissionType.RALLY)),
]
# sent -> what PX4 main (July 2025, SIH) read back
PX4_CASES = [
    (item(22, 6, (0.0, 0.0, 0.0, NAN), 1.000001255013899), item(22, 6, (0.0, 0.0, 0.0, NAN), f32(1.000001255013899))),
    (item(16, 3, (0.0, 0.0, 0.0, 0.0), 1.05), item(16, 6, z=f32(1.05))),
    (item(5004, 0, (12.34, 0.0, 0.0, 0.0), mission_type=MissionType.FENCE),
     item(5004, 5, (f32(12.34), 0.0, 0.0, 0.0), autocontinue=0, mission_type=MissionType.FENCE)),
    (item(5002, 6, (3.0, 1.5, 2.5, 3.5), 7.5, mission_type=MissionType.FENCE),
     item(5002, 5, (3.0, 0.0, 0.0, 0.0), 7.5, autocontinue=0, mission_type=MissionType.FENCE)),
    (item(5100, 3, (1.0, 2.0, 3.0, 4.0), 15.77, mission_type=MissionType.RALLY),
     item(5100, 6, z=f32(15.77), mission_type=MissionType.RALLY)),
]


@pytest.mark.parametrize("sent, back", ARDUPILOT_CASES)
def test_what_ardupilot_stores_verifies(sent: MissionItem, back: MissionItem) -> None:
    assert diff_items([sent], [back], profile=ARDUPILOT) == []


@pytest.mark.parametrize("sent, back", PX4_CASES)
def test_what_px4_stores_verifies(sent: MissionItem, back: MissionItem) -> None:
    assert diff_items([sent], [back], profile=PX4) == []


@pytest.mark.parametrize("field, wrong", [("x", LAT + 1), ("y", LON - 1), ("command", MavCmd.NAV_LOITER_UNLIM),
                                          ("frame", MavFrame.GLOBAL), ("z", f32(2.06)), ("z", f32(2.08)),
                                          ("param1", 3.0), ("autocontinue", 0)])
def test_a_real_difference_still_fails_on_ardupilot(field: str, wrong: object) -> None:
    sent, back = ARDUPILOT_CASES[2]  # WAYPOINT, hold 2.7 s (kept as 2 s), z 2.07 m (kept as 207 cm)
    diffs = diff_items([sent], [replace(back, **{field: wrong})], profile=ARDUPILOT)
    assert [d.field for d in diffs] == [field]


def test_the_message_says_what_the_autopilot_should_have_stored() -> None:
    sent, back = ARDUPILOT_CASES[1]
    (diff,) = diff_items([sent], [replace(back, z=0.5)], profile=ARDUPILOT)
    assert str(diff) == f"item 0 z: sent 0.53 (stored as {f32(0.52)!r}), read back 0.5"


@pytest.mark.parametrize("field, wrong", [("param4", 0.0), ("param2", 0.0), ("z", 1.01), ("frame", 3)])
def test_px4_keeps_what_ardupilot_drops(field: str, wrong: object) -> None:
    """PX4 keeps NaN yaw, the acceptance radius and float altitudes: the ArduPilot rules do not apply."""
    sent = item(16, 6, (0.0, 0.5, 0.0, NAN), 1.005)
    assert [d.field for d in diff_items([sent], [replace(PX4.stored(sent), **{field: wrong})], profile=PX4)] == [field]


def test_commands_outside_the_tables_are_compared_as_sent_after_the_frame_mapping() -> None:
    spline = item(82, 6, (1.5, 0.0, 0.0, NAN), 3.0)  # NAV_SPLINE_WAYPOINT: not modelled
    assert ARDUPILOT.stored(spline) == replace(spline, frame=3)
    diffs = diff_items([spline], [replace(spline, frame=3, param1=1.0)], profile=ARDUPILOT)
    assert [d.field for d in diffs] == ["param1"]


def test_ardupilot_altitude_is_truncated_centimetres_of_float32_and_the_wire_value_hits_each_centimetre() -> None:
    assert ardupilot_alt_cm(0.53) == 52 and ardupilot_alt_cm(1.05) == 104 and ardupilot_alt_cm(-0.53) == -52
    assert ardupilot_alt_from_cm(52) == f32(0.52)
    for cm in range(-20000, 100001, 7):
        wire = ardupilot_wire_alt(cm / 100)
        assert ardupilot_alt_cm(wire) == cm
        assert abs(wire - cm / 100) <= 2 * abs(float(np.spacing(np.float32(cm / 100)))) + 1e-12
    assert ardupilot_wire_alt(0.534) == ardupilot_wire_alt(0.53)
    assert ardupilot_wire_alt(0.536) == ardupilot_wire_alt(0.54)


def test_native_form_loses_nothing_the_autopilot_keeps() -> None:
    """What the compiler emits for ArduPilot is stored as exactly that (frames, yaw 0, the centimetre);
    the params ArduPilot ignores (acceptance radius) stay as the user set them."""
    wp = item(16, 6, (0.0, 0.5, 0.0, NAN), 2.0699999)
    native = ARDUPILOT.native(wp)
    assert (native.frame, native.param2, native.param4) == (3, 0.5, 0.0)
    assert ardupilot_alt_cm(native.z) == 207
    assert ARDUPILOT.stored(native) == replace(native, param2=0.0, z=f32(2.07))
    assert profile_for("px4").native(replace(wp, frame=3)) == wp
