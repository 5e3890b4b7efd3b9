"""``uavgso.mission.validate``: what MAVLink, the earth and each autopilot allow in a mission, item by item."""

from __future__ import annotations

import math
import re
from dataclasses import replace

import pytest

from uavgso.errors import MissionFileError
from uavgso.sim.testing import sample_fence, sample_mission, sample_rally
from uavgso.sim.vehicle_state import DEFAULT_HOME
from uavgso.mission.items import GeoPoint, MavCmd, MavFrame, MissionItem, MissionPlan, MissionType
from uavgso.autopilot.profiles import ARDUPILOT, PX4
from uavgso.mission.source import open_mission
from uavgso.mission.validate import FLOAT32_MAX, item_problem, require_mission_items, validate_plan

from conftest import MISSIONS


def plan(autopilot: str = "px4", **lists: tuple[MissionItem, ...]) -> MissionPlan:
    base = {"mission": sample_mission(6, autopilot), "fence": sample_fence(), "rally": sample_rally()}
    return MissionPlan(**{**base, **lists}, home=DEFAULT_HOME, autopilot=autopilot)


def with_item(autopilot: str, index: int, **changes: object) -> MissionPlan:
    mission = list(sample_mission(6, autopilot))
    mission[index] = replace(mission[index], **changes)
    return plan(autopilot, mission=tuple(mission))


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_valid_plans_pass_unchanged(autopilot):
    p = plan(autopilot)
    assert validate_plan(p) is p


@pytest.mark.parametrize("name", ["map1", "threats2d"])
def test_compiled_missions_pass_for_both_autopilots(name):
    source = open_mission(MISSIONS / f"{name}.yaml")  # planned once, compiled and validated per autopilot
    for autopilot in ("px4", "ardupilot"):
        compiled = source.plan_for(autopilot)
        assert compiled.autopilot == autopilot and validate_plan(compiled) is compiled


@pytest.mark.parametrize("changes, message", [
    ({"x": 900_000_001}, "latitude 90.0000001 is outside"),
    ({"y": -1_800_000_001}, "longitude -180.0000001 is outside"),
    ({"command": 9999}, "command 9999 is not a MAV_CMD"),
    ({"command": 65536}, "outside uint16"),
    ({"frame": 23}, "frame 23 is not a MAV_FRAME"),
    ({"current": 2}, "current 2"),
    ({"autocontinue": 300}, "autocontinue 300"),
    ({"param1": math.nan}, "param1 is NaN"),  # NAV_WAYPOINT's hold time: MAVLink gives NaN no meaning
    ({"param3": 4e38}, "param3 4e+38 is beyond float32"),
    ({"z": math.inf}, "altitude (z) inf"),
    ({"z": math.nan}, "altitude (z) is NaN"),
    ({"seq": 7}, "seq 7 at position 1"),
    ({"mission_type": MissionType.FENCE}, "mission_type 1 in the mission list"),
    ({"command": MavCmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION}, "belongs in the fence or rally list"),
])
def test_impossible_mission_items_are_named_with_seq_and_field(changes, message):
    with pytest.raises(MissionFileError, match=r"mission item 1\b.*" + re.escape(message)):
        validate_plan(with_item("px4", 1, **changes))


def test_the_largest_float32_and_the_poles_are_allowed():
    p = with_item("px4", 1, param3=FLOAT32_MAX, x=900_000_000, y=-1_800_000_000)
    assert validate_plan(p) is p


def test_nan_is_allowed_where_mavlink_gives_it_a_meaning_and_the_autopilot_takes_it():
    """NAV_LOITER_TIME's param4 is 'NaN to use the current system yaw heading mode': PX4 takes it, ArduPilot
    refuses NaN in every param but param4 of a few commands (it would answer INVALID_PARAM4 mid-upload)."""
    loiter = MissionItem(seq=5, frame=MavFrame.GLOBAL_RELATIVE_ALT_INT, command=MavCmd.NAV_LOITER_TIME,
                         param1=5.0, param4=math.nan, x=473977420, y=85455940, z=5.0)
    px4 = list(sample_mission(6, "px4"))
    px4[5] = loiter
    assert validate_plan(plan("px4", mission=tuple(px4)))
    ardupilot = list(sample_mission(6, "ardupilot"))
    ardupilot[5] = loiter
    with pytest.raises(MissionFileError, match=r"mission item 5 \(NAV_LOITER_TIME\): param4 is NaN"):
        validate_plan(plan("ardupilot", mission=tuple(ardupilot)))
    assert item_problem(replace(loiter, command=MavCmd.NAV_WAYPOINT), MissionType.MISSION, ARDUPILOT) is None


def test_ardupilot_keeps_altitudes_in_int32_centimetres():
    assert item_problem(replace(sample_mission(6)[1], z=3e7), MissionType.MISSION, PX4) is None
    problem = item_problem(replace(sample_mission(6)[1], z=3e7), MissionType.MISSION, ARDUPILOT)
    assert problem and "beyond what ardupilot stores" in problem


def test_rtl_may_leave_its_unused_altitude_nan():
    rtl = replace(sample_mission(6)[5], z=math.nan)
    assert item_problem(rtl, MissionType.MISSION, PX4) is None


@pytest.mark.parametrize("fence, message", [
    (lambda f: f[:3], "polygon of 4 vertices is broken"),
    (lambda f: (replace(f[0], param1=3.5), *f[1:]), "vertex count .* 3.5"),
    (lambda f: (*f[:3], replace(f[3], command=MavCmd.NAV_FENCE_POLYGON_VERTEX_EXCLUSION)), "broken"),
    (lambda f: (replace(f[0], command=MavCmd.NAV_WAYPOINT), *f[1:]), "NAV_WAYPOINT is not a fence command"),
    (lambda f: (replace(f[0], command=MavCmd.NAV_FENCE_CIRCLE_INCLUSION, param1=-1.0), *f[1:]), "circle radius"),
    (lambda f: (f[0], replace(f[1], x=5_000_000_000), *f[2:]), "fence item 1 .*latitude 500"),
])
def test_broken_fences_are_refused(fence, message):
    with pytest.raises(MissionFileError, match=message):
        validate_plan(plan(fence=tuple(fence(sample_fence()))))


def test_rally_lists_hold_rally_points_only():
    with pytest.raises(MissionFileError, match="rally item 0 .*is not a rally point"):
        validate_plan(plan(rally=(replace(sample_rally()[0], command=MavCmd.NAV_WAYPOINT),)))


def test_home_must_be_on_the_earth():
    with pytest.raises(MissionFileError, match="planned home: latitude 91"):
        validate_plan(replace(plan(), home=GeoPoint(91.0, 8.5, 488.0)))
    with pytest.raises(MissionFileError, match="planned home: altitude inf"):
        validate_plan(replace(plan(), home=GeoPoint(47.0, 8.5, math.inf)))


def test_a_plan_without_mission_items_is_refused_saying_why():
    require_mission_items(plan(), "p.plan", "x")
    for empty in (plan("px4", mission=()), plan("ardupilot", mission=sample_mission(6, "ardupilot")[:1])):
        with pytest.raises(MissionFileError, match="p.plan: the plan has no mission items; uploading"):
            require_mission_items(empty, "p.plan", "uploading it would clear the vehicle's mission")
