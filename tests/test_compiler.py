"""The mission compiler: waypoints (ENU) -> MAVLink items for PX4 and ArduPilot, and the geofence."""

from __future__ import annotations

import logging
import math
from typing import Any

import numpy as np
import pytest

from uavgso.errors import UsageError
from uavgso.geo import enu_to_geodetic, geodetic_to_enu
from uavgso.mission.compiler import compile_fence, compile_mission, compile_plan
from uavgso.mission.items import MavCmd, MavFrame, MissionItem, MissionType
from uavgso.autopilot.profiles import ARDUPILOT, ardupilot_alt_cm, profile_for, profile_for_autopilot_id
from uavgso.spec import MissionSpec
from uavgso.mission_file import parse_mission

BASE: dict[str, Any] = {
    "name": "compiler-test",
    "home": {"lat_deg": 47.397742, "lon_deg": 8.545594, "alt_amsl_m": 488.0},
    "bounds": {"min": [-50, -20, 0], "max": [3000, 2500, 120]},
    "grid": {"step_m": 1.0},
    "start": [0, 0, 5],
    "goal": [2900, 2400, 60],
    "vehicle": {"cruise_speed_m_s": 4.0, "max_speed_m_s": 6.0, "acceptance_radius_m": 1.5},
}

# A hand-made "smoothed path" that spans a few km, with odd fractions of a metre.
WAYPOINTS = np.array([
    [0.0, 0.0, 5.0],
    [12.345, -7.891, 11.25],
    [480.5, 310.125, 40.0],
    [1999.99, 1500.01, 85.5],
    [2900.0, 2400.0, 60.0],
])


def make_spec(**mission: Any) -> MissionSpec:
    return parse_mission({**BASE, "mission": mission})


RELATIVE_FRAME = {"px4": MavFrame.GLOBAL_RELATIVE_ALT_INT, "ardupilot": MavFrame.GLOBAL_RELATIVE_ALT}


def positional(items: tuple[MissionItem, ...], command: int) -> list[MissionItem]:
    """The flown items with this command (ArduPilot's seq-0 home item, frame GLOBAL, left out)."""
    return [it for it in items if it.command == command and it.frame in RELATIVE_FRAME.values()]


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_every_waypoint_converts_back_within_a_centimetre(autopilot: str) -> None:
    spec = make_spec(autopilot=autopilot)
    plan = compile_mission(WAYPOINTS, spec)
    wps = positional(plan.mission, MavCmd.NAV_WAYPOINT)
    assert len(wps) == len(WAYPOINTS)
    for item, expected in zip(wps, WAYPOINTS):
        assert item.frame == RELATIVE_FRAME[autopilot]
        assert isinstance(item.x, int) and isinstance(item.y, int)
        back = geodetic_to_enu(item.x / 1e7, item.y / 1e7, item.z, spec.home)[0]
        assert np.linalg.norm(back - expected) < 0.01, (back, expected)


def test_waypoint_params_acceptance_radius_and_yaw() -> None:
    plan = compile_mission(WAYPOINTS, make_spec())
    for item in positional(plan.mission, MavCmd.NAV_WAYPOINT):
        assert item.param1 == 0.0  # no hold
        assert item.param2 == 1.5 and item.param2 > 0  # the vehicle's acceptance radius, never "default"
        assert item.param3 == 0.0
        assert math.isnan(item.param4)  # yaw: the vehicle's yaw mode


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_sequence_is_contiguous_with_one_current_item(autopilot: str) -> None:
    plan = compile_mission(WAYPOINTS, make_spec(), autopilot=autopilot)
    assert [it.seq for it in plan.mission] == list(range(len(plan.mission)))
    current = [it.seq for it in plan.mission if it.current == 1]
    first_flown = 1 if autopilot == "ardupilot" else 0
    assert current == [first_flown]
    assert all(it.mission_type == MissionType.MISSION for it in plan.mission)
    assert all(it.autocontinue == 1 for it in plan.mission)
    assert plan.autopilot == autopilot


def test_px4_layout_starts_with_takeoff_then_speed() -> None:
    spec = make_spec(autopilot="px4")
    plan = compile_mission(WAYPOINTS, spec)
    cmds = [it.command for it in plan.mission]
    assert cmds == [MavCmd.NAV_TAKEOFF, MavCmd.DO_CHANGE_SPEED] + [MavCmd.NAV_WAYPOINT] * 5 + [MavCmd.NAV_RETURN_TO_LAUNCH]
    takeoff, speed = plan.mission[0], plan.mission[1]
    assert takeoff.frame == MavFrame.GLOBAL_RELATIVE_ALT_INT and takeoff.z == pytest.approx(5.0, abs=1e-6)
    assert (takeoff.x, takeoff.y) == (plan.mission[2].x, plan.mission[2].y)  # above the start
    assert math.isnan(takeoff.param4)
    assert speed.frame == MavFrame.MISSION
    assert (speed.param1, speed.param2, speed.param3) == (1.0, 4.0, -1.0)
    assert plan.home is not None and plan.home.alt_m == 488.0


def test_ardupilot_has_home_item_at_seq0_and_px4_does_not() -> None:
    px4 = compile_mission(WAYPOINTS, make_spec(), autopilot="px4").mission
    apm = compile_mission(WAYPOINTS, make_spec(), autopilot="ardupilot").mission
    assert px4[0].command == MavCmd.NAV_TAKEOFF
    home = apm[0]
    assert home.seq == 0 and home.command == MavCmd.NAV_WAYPOINT and home.frame == MavFrame.GLOBAL
    assert (home.x, home.y, home.z) == (473977420, 85455940, 488.0)
    assert home.current == 0
    assert len(apm) == len(px4) + 1
    # Apart from seq and the home item, the list is PX4's in ArduPilot's native form; the profile strips
    # the home item back off.
    assert profile_for("ardupilot").without_home_item(apm) == tuple(ARDUPILOT.native(item) for item in px4)


def test_ardupilot_items_are_in_the_form_ardupilot_stores() -> None:
    """Frame 3 (not 6), yaw 0 (not NaN), altitudes that ArduPilot stores as the nearest centimetre; the
    acceptance radius stays in param2, and the parameter ArduCopter uses instead is named."""
    spec = make_spec()
    plan = compile_mission(WAYPOINTS, spec, autopilot="ardupilot")
    flown = plan.mission[1:]
    assert {it.frame for it in flown} == {MavFrame.GLOBAL_RELATIVE_ALT, MavFrame.MISSION}
    assert not any(math.isnan(v) for it in flown for v in (it.param1, it.param2, it.param3, it.param4))
    for it in positional(flown, MavCmd.NAV_WAYPOINT):
        assert ardupilot_alt_cm(it.z) == round(it.z * 100)
        assert it.param2 == 1.5
    px4 = compile_mission(WAYPOINTS, spec, autopilot="px4")
    exact = [it.z for it in positional(px4.mission, MavCmd.NAV_WAYPOINT)]
    stored = [ardupilot_alt_cm(it.z) / 100 for it in positional(flown, MavCmd.NAV_WAYPOINT)]
    assert stored == pytest.approx(exact, abs=0.005)  # rounded to the nearest centimetre, not truncated
    assert plan.metadata["acceptance_radius_param"] == "WPNAV_RADIUS"
    assert "acceptance_radius_param" not in px4.metadata


def test_end_rtl() -> None:
    end = compile_mission(WAYPOINTS, make_spec(end="rtl")).mission[-1]
    assert end.command == MavCmd.NAV_RETURN_TO_LAUNCH and end.frame == MavFrame.MISSION
    assert (end.x, end.y, end.z) == (0, 0, 0.0)


def test_end_land_at_goal() -> None:
    plan = compile_mission(WAYPOINTS, make_spec(end="land"))
    end, goal = plan.mission[-1], plan.mission[-2]
    assert end.command == MavCmd.NAV_LAND and end.frame == MavFrame.GLOBAL_RELATIVE_ALT_INT
    assert (end.x, end.y) == (goal.x, goal.y) and end.z == 0.0


def test_end_loiter_time_at_goal() -> None:
    plan = compile_mission(WAYPOINTS, make_spec(end="loiter", loiter_time_s=30))
    end, goal = plan.mission[-1], plan.mission[-2]
    assert end.command == MavCmd.NAV_LOITER_TIME and end.param1 == 30.0
    assert (end.x, end.y, end.z) == (goal.x, goal.y, goal.z)


def test_end_loiter_unlimited_when_no_time() -> None:
    plan = compile_mission(WAYPOINTS, make_spec(end="loiter", loiter_time_s=0))
    end, goal = plan.mission[-1], plan.mission[-2]
    assert end.command == MavCmd.NAV_LOITER_UNLIM
    assert (end.x, end.y, end.z) == (goal.x, goal.y, goal.z)


def test_low_start_takes_off_to_one_metre_and_says_so(caplog: pytest.LogCaptureFixture) -> None:
    wps = WAYPOINTS.copy()
    wps[0, 2] = 0.2
    with caplog.at_level(logging.WARNING, logger="uavgso.mission.compiler"):
        plan = compile_mission(wps, make_spec())
    assert plan.mission[0].z == 1.0
    assert plan.metadata["takeoff_alt_m"] == 1.0
    assert "NAV_TAKEOFF climbs to 1.0 m" in caplog.text
    assert plan.mission[2].z == pytest.approx(0.2, abs=1e-6)  # the waypoint itself is unchanged


@pytest.mark.parametrize("bad, match", [
    (np.zeros((0, 3)), "no waypoints"),
    (np.array([[0.0, 0.0, 5.0], [1.0, math.nan, 5.0]]), "waypoint 1 is not finite"),
    (np.array([[0.0, 0.0, math.inf]]), "waypoint 0 is not finite"),
    (np.zeros((3, 2)), "shape"),
    ([["a", "b", "c"]], "numeric"),
])
def test_nonsense_waypoints_are_usage_errors(bad: Any, match: str) -> None:
    with pytest.raises(UsageError, match=match):
        compile_mission(bad, make_spec())


def test_unknown_autopilot_is_a_usage_error() -> None:
    with pytest.raises(UsageError, match="unknown autopilot"):
        compile_mission(WAYPOINTS, make_spec(), autopilot="betaflight")


def test_too_many_items_for_the_profile() -> None:
    wps = np.column_stack([np.arange(600.0), np.zeros(600), np.full(600, 10.0)])
    with pytest.raises(UsageError, match="more than px4 accepts"):
        compile_mission(wps, make_spec(), autopilot="px4")


def test_fence_is_bounds_rectangle_inclusion_polygon() -> None:
    spec = make_spec()
    fence = compile_fence(spec, "px4")
    assert len(fence) == 4
    assert [it.seq for it in fence] == [0, 1, 2, 3]
    assert [it.current for it in fence] == [1, 0, 0, 0]
    for item in fence:
        assert item.command == MavCmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION
        assert item.param1 == 4.0 and item.frame == MavFrame.GLOBAL_INT
        assert item.mission_type == MissionType.FENCE and item.autocontinue == 0
    corners = geodetic_to_enu([it.x / 1e7 for it in fence], [it.y / 1e7 for it in fence], 0.0, spec.home)
    expected = [[-50, -20], [3000, -20], [3000, 2500], [-50, 2500]]
    np.testing.assert_allclose(corners[:, :2], expected, atol=0.01)


def test_fence_margin_grows_the_rectangle() -> None:
    spec = make_spec()
    fence = compile_fence(spec, margin_m=5.0)
    corners = geodetic_to_enu([it.x / 1e7 for it in fence], [it.y / 1e7 for it in fence], 0.0, spec.home)
    np.testing.assert_allclose(corners[0, :2], [-55, -25], atol=0.01)
    with pytest.raises(UsageError):
        compile_fence(spec, margin_m=-1.0)


@pytest.mark.parametrize("autopilot, param", [("px4", "GF_MAX_VER_DIST"), ("ardupilot", "FENCE_ALT_MAX")])
def test_compile_plan_bundles_fence_home_and_ceiling(autopilot: str, param: str) -> None:
    spec = make_spec(autopilot=autopilot)
    plan = compile_plan(WAYPOINTS, spec)
    assert plan.autopilot == autopilot
    assert plan.fence == compile_fence(spec, autopilot)
    assert plan.metadata["fence_alt_max_m"] == 120.0
    assert plan.metadata["fence_alt_max_param"] == param
    assert plan.home is not None and (plan.home.lat_deg, plan.home.lon_deg) == (47.397742, 8.545594)


def test_compile_plan_without_fence() -> None:
    plan = compile_plan(WAYPOINTS, make_spec(fence=False))
    assert plan.fence == ()
    assert "fence_alt_max_m" not in plan.metadata


def test_single_waypoint_mission() -> None:
    plan = compile_mission(np.array([[3.0, 4.0, 10.0]]), make_spec(end="land"))
    assert [it.command for it in plan.mission] == [MavCmd.NAV_TAKEOFF, MavCmd.DO_CHANGE_SPEED,
                                                    MavCmd.NAV_WAYPOINT, MavCmd.NAV_LAND]
    lat, lon, _ = enu_to_geodetic([3.0, 4.0, 10.0], make_spec().home)
    assert plan.mission[-1].x == round(lat[0] * 1e7) and plan.mission[-1].y == round(lon[0] * 1e7)


def test_profiles_by_name_and_autopilot_id() -> None:
    assert profile_for("PX4").mav_autopilot == 12 and not profile_for("px4").home_item_at_seq0
    assert profile_for("ardupilot").mav_autopilot == 3 and profile_for("ardupilot").home_item_at_seq0
    assert profile_for_autopilot_id(12).name == "px4"
    assert profile_for_autopilot_id(3).name == "ardupilot"
    with pytest.raises(UsageError, match="MAV_AUTOPILOT 0"):
        profile_for_autopilot_id(0)
