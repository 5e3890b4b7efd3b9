"""QGC .plan and WPL 110 files: writing, reading back, pymavlink's loader, the source loader, ``export``."""

from __future__ import annotations

import os

os.environ["MAVLINK20"] = "1"  # before pymavlink is imported anywhere in this process (mission_type field)

import argparse
import copy
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from uavgso.cli import export
from uavgso.errors import MissionFileError, UsageError
from uavgso.mission.compiler import compile_plan
from uavgso.mission.items import MavCmd, MavFrame, MissionItem, MissionPlan, MissionType
from uavgso.mission.planfile import plan_from_json, plan_to_json, read_plan, write_plan
from uavgso.mission.source import load_mission_plan
from uavgso.mission.wpl import plan_to_wpl, read_wpl, write_wpl
from uavgso.spec import MissionSpec
from uavgso.mission_file import parse_mission

SPEC: dict[str, Any] = {
    "name": "planfile-test",
    "home": {"lat_deg": 47.397742, "lon_deg": 8.545594, "alt_amsl_m": 488.0},
    "bounds": {"min": [0, -5, 0], "max": [10, 20, 6]},
    "grid": {"step_m": 0.25},
    "start": [0, -4, 1],
    "goal": [2, 17, 3],
    "vehicle": {"cruise_speed_m_s": 2.0, "max_speed_m_s": 3.0, "acceptance_radius_m": 0.5},
}
WAYPOINTS = np.array([[0.0, -4.0, 1.0], [1.3, 3.7, 2.25], [4.2, 9.9, 4.5], [2.0, 17.0, 3.0]])


def make_spec(**mission: Any) -> MissionSpec:
    return parse_mission({**SPEC, "mission": mission})


def make_plan(autopilot: str, **mission: Any) -> MissionPlan:
    return compile_plan(WAYPOINTS, make_spec(**mission), autopilot=autopilot)


def same_float(a: float, b: float) -> bool:
    """Equal after float32 rounding (what MISSION_ITEM_INT carries), NaN equal to NaN."""
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    return bool(np.float32(a) == np.float32(b))


def assert_same_items(got: tuple[MissionItem, ...], want: tuple[MissionItem, ...]) -> None:
    assert len(got) == len(want)
    for g, w in zip(got, want):
        ints = ("seq", "frame", "command", "x", "y", "current", "autocontinue", "mission_type")
        assert {k: getattr(g, k) for k in ints} == {k: getattr(w, k) for k in ints}, (g, w)
        for name in ("param1", "param2", "param3", "param4", "z"):
            assert same_float(getattr(g, name), getattr(w, name)), (name, g, w)


# ------------------------------------------------------------------------------------------------ .plan


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
@pytest.mark.parametrize("end", ["rtl", "land", "loiter"])
def test_plan_round_trip(tmp_path: Path, autopilot: str, end: str) -> None:
    plan = make_plan(autopilot, end=end, loiter_time_s=12.5 if end == "loiter" else 0)
    path = write_plan(plan, tmp_path / "m.plan")
    back = read_plan(path)
    assert back.autopilot == autopilot
    assert back.home == plan.home
    assert_same_items(back.mission, plan.mission)
    assert_same_items(back.fence, plan.fence)
    assert back.rally == ()
    assert back.metadata["fence_alt_max_m"] == 6.0


def test_nan_is_null_and_never_bare(tmp_path: Path) -> None:
    text = plan_to_json(make_plan("px4"))
    assert "NaN" not in text and "nan" not in text.lower()
    doc = json.loads(text, parse_constant=lambda c: pytest.fail(f"bare {c} in .plan"))
    takeoff = doc["mission"]["items"][0]
    assert takeoff["command"] == MavCmd.NAV_TAKEOFF and takeoff["params"][3] is None


@pytest.mark.parametrize("autopilot, firmware", [("px4", 12), ("ardupilot", 3)])
def test_plan_layout_is_what_qgc_writes(autopilot: str, firmware: int) -> None:
    plan = make_plan(autopilot)
    doc = json.loads(plan_to_json(plan))
    assert (doc["fileType"], doc["version"], doc["groundStation"]) == ("Plan", 1, "uavgso")
    mission = doc["mission"]
    assert mission["version"] == 2 and mission["firmwareType"] == firmware and mission["vehicleType"] == 2
    assert mission["hoverSpeed"] == 2.0 and mission["globalPlanAltitudeMode"] == 1
    assert mission["plannedHomePosition"] == [47.397742, 8.545594, 488.0]
    items = mission["items"]
    flown = plan.mission[1:] if autopilot == "ardupilot" else plan.mission
    assert len(items) == len(flown)  # the ArduPilot home item is plannedHomePosition, not an item
    assert [it["doJumpId"] for it in items] == list(range(1, len(items) + 1))
    assert {it["frame"] for it in items} == {3, 2}
    for raw, item in zip(items, flown):
        assert raw["type"] == "SimpleItem" and raw["command"] == item.command and len(raw["params"]) == 7
        if raw["frame"] == 3:
            assert raw["params"][4] == item.x / 1e7 and raw["params"][5] == item.y / 1e7
            assert raw["AltitudeMode"] == 1 and raw["Altitude"] == item.z
    fence = doc["geoFence"]
    assert fence["version"] == 2 and fence["circles"] == []
    (polygon,) = fence["polygons"]
    assert polygon["inclusion"] is True and polygon["version"] == 1
    assert polygon["polygon"] == [[it.x / 1e7, it.y / 1e7] for it in plan.fence]
    assert doc["rallyPoints"] == {"version": 2, "points": []}


QGC_MINIMAL = {
    "fileType": "Plan", "version": 1, "groundStation": "QGroundControl",
    "mission": {
        "version": 2, "firmwareType": 12, "vehicleType": 2, "cruiseSpeed": 15, "hoverSpeed": 5,
        "globalPlanAltitudeMode": 1, "plannedHomePosition": [47.397742, 8.545594, 488.0],
        "items": [
            {"type": "SimpleItem", "autoContinue": True, "command": 22, "doJumpId": 1, "frame": 3,
             "params": [0, 0, 0, None, 47.397742, 8.545594, 10],
             "AMSLAltAboveTerrain": None, "Altitude": 10, "AltitudeMode": 1},
            {"type": "SimpleItem", "autoContinue": True, "command": 16, "doJumpId": 2, "frame": 0,
             "params": [0, 2, 0, None, 47.397942, 8.545594, 498]},
            {"type": "SimpleItem", "autoContinue": False, "command": 20, "doJumpId": 3, "frame": 2,
             "params": [0, 0, 0, 0, 0, 0, 0]},
        ],
    },
    "geoFence": {"version": 2, "polygons": [],
                 "circles": [{"inclusion": False, "version": 1, "circle": {"center": [47.3978, 8.5456], "radius": 7.5}}]},
    "rallyPoints": {"version": 2, "points": [[47.398, 8.546, 20]]},
}


def test_reads_a_qgc_written_plan() -> None:
    plan = plan_from_json(json.dumps(QGC_MINIMAL))
    assert plan.autopilot == "px4"
    takeoff, wp, rtl = plan.mission
    assert (takeoff.frame, takeoff.command, takeoff.x, takeoff.y, takeoff.z) == (6, 22, 473977420, 85455940, 10.0)
    assert math.isnan(takeoff.param4) and takeoff.current == 1
    assert wp.frame == MavFrame.GLOBAL_INT and wp.param2 == 2.0 and wp.current == 0
    assert rtl.frame == MavFrame.MISSION and rtl.autocontinue == 0
    (circle,) = plan.fence
    assert circle.command == MavCmd.NAV_FENCE_CIRCLE_EXCLUSION and circle.param1 == 7.5
    assert circle.mission_type == MissionType.FENCE and (circle.x, circle.y) == (473978000, 85456000)
    (rally,) = plan.rally
    assert rally.command == MavCmd.NAV_RALLY_POINT and rally.mission_type == MissionType.RALLY and rally.z == 20.0
    # ...and it writes back out to the same items (circle and rally point included).
    assert_same_items(plan_from_json(plan_to_json(plan)).fence, plan.fence)
    assert_same_items(plan_from_json(plan_to_json(plan)).rally, plan.rally)


def test_autopilot_override_adds_or_drops_the_home_item() -> None:
    text = plan_to_json(make_plan("px4"))
    as_apm = plan_from_json(text, autopilot="ardupilot")
    assert as_apm.autopilot == "ardupilot" and as_apm.mission[0].frame == MavFrame.GLOBAL
    assert_same_items(as_apm.mission, make_plan("ardupilot").mission)


def _broken(change: Any) -> str:
    doc = copy.deepcopy(QGC_MINIMAL)
    change(doc)
    return json.dumps(doc)


MALFORMED = [
    ("{not json", "not valid JSON"),
    ('{"fileType": "Plan", "version": 1, "x": NaN}', "bare NaN"),
    ("[]", "expected an object"),
    (_broken(lambda d: d.pop("mission")), "missing key 'mission'"),
    (_broken(lambda d: d.update(fileType="Survey")), "fileType"),
    (_broken(lambda d: d.update(version=2)), "version: expected 1"),
    (_broken(lambda d: d["mission"].update(version=1)), "mission.version"),
    (_broken(lambda d: d["geoFence"].update(version=1)), "geoFence.version"),
    (_broken(lambda d: d.pop("rallyPoints")), "rallyPoints"),
    (_broken(lambda d: d["mission"].update(firmwareType=8)), "firmwareType"),
    (_broken(lambda d: d["mission"].update(plannedHomePosition=[47.0, 8.0])), "plannedHomePosition"),
    (_broken(lambda d: d["mission"]["items"][1]["params"].pop()), "items[1].params: expected 7"),
    (_broken(lambda d: d["mission"]["items"][0]["params"].__setitem__(4, "47.1")), "items[0].params[4]"),
    (_broken(lambda d: d["mission"]["items"][0].update(frame=1)), "items[0].frame"),
    (_broken(lambda d: d["mission"]["items"][2].pop("command")), "missing key 'command'"),
    (_broken(lambda d: d["mission"]["items"].append({"type": "ComplexItem", "complexItemType": "survey"})),
     "ComplexItem (survey) is not supported"),
    (_broken(lambda d: d["geoFence"]["polygons"].append({"inclusion": True, "version": 1, "polygon": [[1, 2]]})),
     "at least 3 vertices"),
]


@pytest.mark.parametrize("text, message", MALFORMED, ids=[m for _, m in MALFORMED])
def test_malformed_plan_is_one_line_mission_file_error(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "bad.plan"
    path.write_text(text)
    with pytest.raises(MissionFileError) as info:
        read_plan(path)
    assert message in str(info.value)
    assert str(info.value).startswith(str(path)) and "\n" not in str(info.value)
    assert info.value.exit_code == 2


def test_missing_plan_file(tmp_path: Path) -> None:
    with pytest.raises(MissionFileError, match="cannot read plan file"):
        read_plan(tmp_path / "nope.plan")


def test_plan_without_home_cannot_be_written() -> None:
    plan = MissionPlan(mission=make_plan("px4").mission)
    with pytest.raises(UsageError, match="home"):
        plan_to_json(plan)


# ------------------------------------------------------------------------------------------ .waypoints


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_wpl_read_by_pymavlink_matches(tmp_path: Path, autopilot: str) -> None:
    """pymavlink's loader (what MAVProxy's ``wp load`` uploads, line by line) reads exactly the items the
    vehicle must hold: for ArduPilot home on line 0 (its seq 0), for PX4 the mission from line 0 (the
    planned home is only a comment, which the loader skips)."""
    from pymavlink import mavwp

    plan = make_plan(autopilot, end="loiter", loiter_time_s=4)
    path = write_wpl(plan, tmp_path / "m.waypoints")
    lines = path.read_text().splitlines()
    assert lines[0] == "QGC WPL 110"
    items = [line for line in lines[1:] if not line.startswith("#")]
    assert all(len(line.split("\t")) == 12 for line in items)
    assert len(lines) - len(items) == (1 if autopilot == "ardupilot" else 2)  # the header (and PX4's comment)

    loader = mavwp.MAVWPLoader()
    assert loader.load(str(path)) == len(items) == len(plan.mission)
    wps = [loader.wp(i) for i in range(loader.count())]
    if autopilot == "ardupilot":
        home = wps[0]
        assert (home.seq, home.frame, home.command) == (0, 0, MavCmd.NAV_WAYPOINT)
        assert round(home.x * 1e7) == 473977420 and round(home.y * 1e7) == 85455940 and home.z == 488.0
        wps, flown = wps[1:], plan.mission[1:]
    else:
        assert wps[0].command == MavCmd.NAV_TAKEOFF  # no home line: MAVProxy uploads the takeoff as seq 0
        flown = plan.mission
    file_frames = {MavFrame.GLOBAL_RELATIVE_ALT_INT: 3, MavFrame.GLOBAL_RELATIVE_ALT: 3, MavFrame.MISSION: 2}
    for msg, item in zip(wps, flown, strict=True):
        assert msg.seq == item.seq
        assert (msg.command, msg.frame, msg.current, msg.autocontinue) == (
            item.command, file_frames[item.frame], item.current, item.autocontinue)
        assert msg.mission_type == MissionType.MISSION
        if item.frame != MavFrame.MISSION:
            assert round(msg.x * 1e7) == item.x and round(msg.y * 1e7) == item.y
        for got, want in ((msg.param1, item.param1), (msg.param2, item.param2), (msg.param3, item.param3),
                          (msg.param4, item.param4), (msg.z, item.z)):
            assert same_float(got, want)


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_wpl_round_trip(tmp_path: Path, autopilot: str) -> None:
    plan = make_plan(autopilot, end="land")
    back = read_wpl(write_wpl(plan, tmp_path / "m.waypoints"), autopilot=autopilot)
    assert_same_items(back.mission, plan.mission)
    assert back.home is not None and back.home.alt_m == 488.0
    assert back.home.lat_deg == pytest.approx(plan.home.lat_deg, abs=1e-7)  # type: ignore[union-attr]


def test_wpl_lat_lon_have_eight_decimals() -> None:
    line = plan_to_wpl(make_plan("px4")).splitlines()[2]
    lat, lon = line.split("\t")[8:10]
    assert len(lat.split(".")[1]) == 8 and len(lon.split(".")[1]) == 8


@pytest.mark.parametrize("text, message", [
    ("QGC WPL 100\n", "first line"),
    ("QGC WPL 110\n", "no home line"),
    ("QGC WPL 110\n0\t0\t0\t16\t0\t0\t0\t0\t47.1\t8.5\t488\n", "expected 12 fields"),
    ("QGC WPL 110\n0\t0\t0\t16\t0\t0\t0\t0\t47.1\t8.5\t488\t1\n2\t0\t3\t16\t0\t0\t0\t0\t47.1\t8.5\t5\t1\n",
     "seq 2 out of order"),
    ("QGC WPL 110\n0\t0\t0\t16\t0\t0\t0\tx\t47.1\t8.5\t488\t1\n", "not a number"),
])
def test_malformed_wpl(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "bad.waypoints"
    path.write_text(text)
    with pytest.raises(MissionFileError, match=message):
        read_wpl(path)


def mavproxy_saved(items: tuple[MissionItem, ...], path: Path) -> Path:
    """``items`` saved as MAVProxy's ``wp save`` does: pymavlink's MAVWPLoader writing the MISSION_ITEMs the
    vehicle returned (MAVProxy turns each MISSION_ITEM_INT into a MISSION_ITEM, frame kept: PX4's INT ids)."""
    from pymavlink import mavutil, mavwp

    loader = mavwp.MAVWPLoader()
    for item in items:
        scale = 1e-7 if item.frame != MavFrame.MISSION else 1.0
        loader.add(mavutil.mavlink.MAVLink_mission_item_message(
            1, 1, item.seq, item.frame, item.command, item.current, item.autocontinue, item.param1, item.param2,
            item.param3, item.param4, item.x * scale, item.y * scale, item.z, MissionType.MISSION))
    loader.save(str(path))
    return path


def test_a_px4_mission_saved_by_mavproxy_keeps_every_item(tmp_path: Path) -> None:
    """MAVProxy saves a PX4 mission without a home line (PX4's seq 0 is its first item): read for PX4 every
    line is an item (the takeoff is not taken for home and dropped), and nothing is taken for a home."""
    plan = make_plan("px4")
    path = mavproxy_saved(plan.mission, tmp_path / "saved.waypoints")
    assert path.read_text().splitlines()[1].split("\t")[3] == "22"  # line 0 is the takeoff
    for autopilot in ("px4", None):  # None: the file's layout (no home line) says PX4
        back = read_wpl(path, autopilot=autopilot)
        assert back.autopilot == "px4" and back.home is None
        assert [i.command for i in back.mission] == [i.command for i in plan.mission]
        assert all(abs(b.x - i.x) <= 10 and abs(b.y - i.y) <= 10  # MAVProxy writes 6 decimals (%f)
                   for b, i in zip(back.mission, plan.mission))
    with pytest.raises(MissionFileError, match="NAV_TAKEOFF in frame 6, not a home line"):
        read_wpl(path, autopilot="ardupilot")  # ArduPilot would overwrite the takeoff with its home
    with pytest.raises(UsageError, match="needs the planned home position"):
        plan_to_json(read_wpl(path))
    assert_same_items(read_wpl(write_wpl(read_wpl(path), tmp_path / "again.waypoints")).mission,
                      read_wpl(path).mission)


def test_an_ardupilot_mission_saved_by_mavproxy_reads_with_its_home(tmp_path: Path) -> None:
    plan = make_plan("ardupilot")
    path = mavproxy_saved(plan.mission, tmp_path / "saved.waypoints")
    back = read_wpl(path)
    assert back.autopilot == "ardupilot" and back.home is not None
    assert back.home.alt_m == 488.0 and [i.command for i in back.mission] == [i.command for i in plan.mission]


def test_px4_files_with_a_home_line_still_read_as_before(tmp_path: Path) -> None:
    """uavgso (before) and Mission Planner (command 0) wrote a home line into PX4 files too: it is home."""
    plan = make_plan("px4")
    lines = plan_to_wpl(make_plan("ardupilot")).splitlines()  # home line, then the same flown items
    for command in ("16", "0"):
        home = lines[1].split("\t")
        home[3] = command
        path = tmp_path / f"old{command}.waypoints"
        path.write_text("\n".join([lines[0], "\t".join(home), *lines[2:]]) + "\n")
        back = read_wpl(path, autopilot="px4")
        assert back.home is not None and back.home.alt_m == 488.0
        assert [i.command for i in back.mission] == [i.command for i in plan.mission]


def test_a_px4_mission_starting_with_an_amsl_waypoint_is_never_taken_for_home(tmp_path: Path) -> None:
    first = MissionItem(seq=0, frame=MavFrame.GLOBAL_INT, command=MavCmd.NAV_WAYPOINT, param4=0.0,
                        x=473977420, y=85455940, z=500.0, current=1)
    plan = make_plan("px4")
    plan = MissionPlan(mission=(first, *(replace_seq(i, i.seq + 1) for i in plan.mission)), home=plan.home)
    back = read_wpl(write_wpl(plan, tmp_path / "amsl.waypoints"), autopilot="px4")  # the home comment says so
    assert_same_items(back.mission, plan.mission)
    with pytest.raises(UsageError, match="takes for the home line"):
        plan_to_wpl(MissionPlan(mission=plan.mission))  # without a home (no comment) it would be


def replace_seq(item: MissionItem, seq: int) -> MissionItem:
    from dataclasses import replace

    return replace(item, seq=seq, current=0)


def test_deeply_nested_metadata_does_not_break_export(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    doc = json.loads(plan_to_json(make_plan("px4")))
    nested: Any = 1
    for _ in range(900):
        nested = {"a": nested}
    doc["uavgso"] = {"deep": nested, "mission_name": "kept"}
    src = tmp_path / "deep.plan"
    src.write_text(json.dumps(doc))
    out = tmp_path / "out.plan"
    assert _run_export(["export", str(src), "-o", str(out)]) == 0
    assert json.loads(out.read_text())["uavgso"]["mission_name"] == "kept"


# ------------------------------------------------------------------------------------ source and export


def test_source_reads_plan_files(tmp_path: Path) -> None:
    plan = make_plan("ardupilot")
    path = write_plan(plan, tmp_path / "m.plan")
    assert_same_items(load_mission_plan(path).mission, plan.mission)
    assert load_mission_plan(path, autopilot="px4").mission[0].command == MavCmd.NAV_TAKEOFF
    with pytest.raises(UsageError, match="planner options"):
        load_mission_plan(path, seed=3)
    with pytest.raises(UsageError, match="unknown mission source"):
        load_mission_plan(tmp_path / "m.json")


def _run_export(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="uavgso")
    export.register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(argv)
    return args.func(args)


def test_export_converts_plan_to_waypoints(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    plan = make_plan("px4")
    src = write_plan(plan, tmp_path / "in.plan")
    out = tmp_path / "out.waypoints"
    assert _run_export(["export", str(src), "-o", str(out), "--autopilot", "ardupilot"]) == 0
    back = read_wpl(out)
    assert_same_items(back.mission, make_plan("ardupilot").mission)
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and str(out) in err
    assert f"{len(back.mission) - 1} mission items (+ home item at seq 0), home on line 0" in err


def test_export_writes_plan_and_summary(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    src = write_plan(make_plan("px4"), tmp_path / "in.plan")
    out = tmp_path / "copy.plan"
    assert _run_export(["export", str(src), "-o", str(out)]) == 0
    assert_same_items(read_plan(out).mission, make_plan("px4").mission)
    err = capsys.readouterr().err
    assert "4 fence vertices" in err and "GF_MAX_VER_DIST" in err


def test_export_rejects_unknown_extension_before_any_work(tmp_path: Path) -> None:
    with pytest.raises(UsageError, match=r"\.plan or \.waypoints"):
        _run_export(["export", str(tmp_path / "missing.yaml"), "-o", str(tmp_path / "out.json")])
