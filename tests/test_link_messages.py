"""Pure parts of the link: the constants module against pymavlink, result words, message conversion, comparison."""

from __future__ import annotations

import math
import os

os.environ.setdefault("MAVLINK20", "1")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from pymavlink.dialects.v20 import common as mavlink2  # noqa: E402

from uavgso.autopilot import mavlink as c  # noqa: E402
from uavgso.link.messages import describe_result, item_from_message, item_int_fields, parse_result  # noqa: E402
from uavgso.link.verify import diff_items, same_float, summarize  # noqa: E402
from uavgso.mission.items import MavCmd, MavFrame, MavMissionResult, MissionItem, MissionType  # noqa: E402


def test_constants_match_pymavlink():
    for name in c.__all__:
        if hasattr(mavlink2, name):
            assert getattr(mavlink2, name) == getattr(c, name), name
    for result in MavMissionResult:
        assert getattr(mavlink2, f"MAV_MISSION_{result.name}") == result
    for kind in MissionType:
        assert getattr(mavlink2, f"MAV_MISSION_TYPE_{kind.name}") == kind
    for frame in MavFrame:
        assert getattr(mavlink2, f"MAV_FRAME_{frame.name}") == frame
    for command in MavCmd:
        assert getattr(mavlink2, f"MAV_CMD_{command.name}") == command


def test_derived_constants_are_the_numbers_mavlink_documents():
    # what the code once wrote by hand: the derived sets and masks must come out the same
    assert c.GLOBAL_FRAMES == {0, 3, 5, 6, 10, 11}
    assert c.LOCAL_FRAMES == {1, 4, 7, 8, 9, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21}
    assert (c.MASK_POS_VEL_YAW, c.MASK_POS_VEL_ACC_YAW) == (0x09C0, 0x0800)
    assert (c.IGNORE_POSITION, c.IGNORE_VELOCITY, c.IGNORE_ACCELERATION, c.IGNORE_YAW) == (7, 7 << 3, 7 << 6, 1 << 10)
    assert c.AUTOPILOT_NAMES == {0: "GENERIC", 3: "ARDUPILOTMEGA", 8: "INVALID", 12: "PX4"}
    assert [c.result_name(r) for r in (0, 2, 5, 6, 42)] == [
        "MAV_RESULT_ACCEPTED", "MAV_RESULT_DENIED", "MAV_RESULT_IN_PROGRESS", "MAV_RESULT_CANCELLED", "MAV_RESULT_42"]


def test_results_in_words():
    assert describe_result(4) == "MAV_MISSION_NO_SPACE (more items than the vehicle can store)"
    assert "MAV_MISSION_DENIED" in describe_result(14)
    assert all("(" in describe_result(r) for r in MavMissionResult)
    assert "does not know" in describe_result(99)
    assert parse_result("no-space") == parse_result("MAV_MISSION_NO_SPACE") == parse_result("4") == 4
    with pytest.raises(KeyError):
        parse_result("MAYBE")


def wire(msg):
    """The message packed into MAVLink 2 bytes and decoded again (float fields become float32)."""
    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    return mav.decode(bytearray(msg.pack(mav)))


def test_item_int_round_trip_through_a_real_message():
    item = MissionItem(seq=3, frame=6, command=16, param1=1.5, param2=2.0, param4=math.nan, x=473977420,
                       y=85455940, z=12.3, current=0, autocontinue=1)
    msg = mavlink2.MAVLink_mission_item_int_message(**item_int_fields(item, 1, 1, MissionType.FENCE))
    back = item_from_message(wire(msg))
    assert back.mission_type == MissionType.FENCE
    # Only the mission type differs (it follows the transfer); z and params went through float32.
    assert [(d.field, d.sent, d.received) for d in diff_items([item], [back])] == [("mission_type", 0, 1)]
    assert back.z == float(np.float32(12.3)) and math.isnan(back.param4)


def test_legacy_mission_item_float_coordinates_are_converted():
    msg = mavlink2.MAVLink_mission_item_message(1, 1, 0, 3, 16, 0, 1, 0, 0, 0, 0, 47.3977421, 8.5455939, 10.0, 0)
    assert (item_from_message(msg).x, item_from_message(msg).y) == (473977421, 85455939)
    on_wire = item_from_message(wire(msg))  # float32 lat/lon: why MISSION_ITEM_INT exists (~1 m here)
    assert (on_wire.x, on_wire.y) == (round(float(np.float32(47.3977421)) * 1e7),
                                      round(float(np.float32(8.5455939)) * 1e7))
    local = item_from_message(mavlink2.MAVLink_mission_item_message(1, 1, 0, 1, 16, 0, 1, 0, 0, 0, 0, 1.25, -2.5,
                                                                    3.0, 0))
    assert (local.x, local.y) == (12500, -25000)  # local frames: metres x 1e4
    raw = item_from_message(mavlink2.MAVLink_mission_item_message(1, 1, 0, 2, 178, 0, 1, 1, 5, -1, 0, 7, 0, 0, 0))
    assert raw.x == 7  # MAV_FRAME_MISSION: x is a plain integer param


def test_float_comparison_rules():
    assert same_float(0.1, float(np.float32(0.1)))  # float32 rounding on the wire
    assert same_float(math.nan, math.nan)
    assert not same_float(math.nan, 0.0)
    assert not same_float(10.0, 10.001)
    assert same_float(488.0, 488.0 * (1 + 5e-7))  # storage rounding within 1e-6


def test_diff_rules():
    sent = [MissionItem(seq=0, frame=0, command=16, x=1, y=2, z=3.0),
            MissionItem(seq=1, frame=6, command=16, x=473977420, y=85455940, z=10.0, current=1)]
    same_but_current = [sent[0], MissionItem(seq=1, frame=6, command=16, x=473977420, y=85455940, z=10.0)]
    assert diff_items(sent, same_but_current) == []
    off_by_one = [sent[0], MissionItem(seq=1, frame=6, command=16, x=473977421, y=85455940, z=10.0)]
    (diff,) = diff_items(sent, off_by_one)
    assert (diff.seq, diff.field, diff.sent, diff.received) == (1, "x", 473977420, 473977421)
    home = [MissionItem(seq=0, frame=0, command=16, x=9, y=9, z=584.08), sent[1]]
    assert len(diff_items(sent, home)) == 3
    assert diff_items(sent, home, skip_home=True) == []
    short = diff_items(sent, sent[:1])
    assert str(short[0]) == "2 items uploaded but 1 read back"
    many = diff_items(sent * 3, [MissionItem(seq=0, frame=2, command=20)] * 6)
    assert summarize(many).endswith(f"and {len(many) - 3} more")
