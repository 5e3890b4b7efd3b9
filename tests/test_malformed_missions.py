"""Malformed and impossible missions through ``export`` and ``upload``: every one is exit 2 with one line
naming the field, without a traceback or a hang, nothing is written, and the vehicle's lists are as they
were (nothing partial is left on it).

Each case is one mutation of a valid base file (a ``.plan``, an ArduPilot ``.waypoints`` and a small
mission YAML), made here. The commands run in-process against one fake PX4 autopilot on loopback that
holds a known mission; each call runs on a worker thread with a deadline, so a hang fails the test.
"""

from __future__ import annotations

import copy
import json
import os
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
import yaml

from uavgso.cli.main import main
from uavgso.sim.fake_autopilot import FakeAutopilot
from uavgso.sim.testing import sample_fence, sample_mission, sample_rally
from uavgso.sim.vehicle_state import DEFAULT_HOME
from uavgso.mission.items import MissionPlan, MissionType
from uavgso.mission.planfile import plan_to_json
from uavgso.mission.wpl import plan_to_wpl

DEADLINE_S = 60.0  # per CLI call: far above what any refusal takes, far below "hangs"

TINY_MISSION = {
    "name": "tiny",
    "home": {"lat_deg": 47.397742, "lon_deg": 8.545594, "alt_amsl_m": 488.0},
    "bounds": {"min": [0, 0, 0], "max": [10, 10, 4]},
    "grid": {"step_m": 1.0},
    "obstacles": [{"type": "box", "min": [4, 0, 0], "max": [6, 7, 4]}],
    "start": [1, 1, 1],
    "goal": [9, 1, 1],
    "planner": {"algorithm": "dijkstra"},
    "vehicle": {"cruise_speed_m_s": 2.0, "max_speed_m_s": 3.0, "max_accel_m_s2": 2.0, "acceptance_radius_m": 0.5},
    "mission": {"end": "rtl", "autopilot": "px4", "fence": True},
}


def base_plan_doc() -> dict[str, Any]:
    """A PX4 .plan: takeoff, waypoints, a speed change, RTL (mission.items[1] is a NAV_WAYPOINT), a
    4-vertex inclusion polygon, one rally point."""
    plan = MissionPlan(mission=sample_mission(6, "px4"), fence=sample_fence(), rally=sample_rally(),
                       home=DEFAULT_HOME, autopilot="px4")
    return json.loads(plan_to_json(plan))


def base_wpl_lines() -> list[list[str]]:
    """An ArduPilot .waypoints file as fields per line: [0] the header, [1] home, [2] the takeoff, [3] a
    NAV_WAYPOINT, [4] DO_CHANGE_SPEED."""
    plan = MissionPlan(mission=sample_mission(6, "ardupilot"), home=DEFAULT_HOME, autopilot="ardupilot")
    return [line.split("\t") for line in plan_to_wpl(plan).splitlines()]


# ------------------------------------------------------------------------------------------------ cases

@dataclass(frozen=True)
class Case:
    id: str
    suffix: str
    text: Callable[[], str | bytes]
    field: str  # what the one error line must name
    args: tuple[str, ...] = ()  # extra options for both commands
    export_to: str = ".plan"
    special: str | None = None  # "fifo", "dir", "device", "missing": no text, a non-regular path


def plan_case(id: str, mutate: Callable[[dict[str, Any]], Any], field: str, **kw: Any) -> Case:
    def text() -> str:
        doc = base_plan_doc()
        replaced = mutate(doc)
        return replaced if isinstance(replaced, str) else json.dumps(doc)
    return Case(f"plan-{id}", ".plan", text, field, **kw)


def raw_plan_case(id: str, old: str, new: str, field: str) -> Case:
    """A textual edit of the JSON (for what json.dumps cannot write: 1e999, bare NaN, huge integers)."""
    def text() -> str:
        source = json.dumps(base_plan_doc())
        assert old in source
        return source.replace(old, new, 1)
    return Case(f"plan-{id}", ".plan", text, field)


def wpl_case(id: str, mutate: Callable[[list[list[str]]], Any], field: str, **kw: Any) -> Case:
    def text() -> str:
        lines = base_wpl_lines()
        mutate(lines)
        return "\n".join("\t".join(f) for f in lines) + "\n"
    return Case(f"wpl-{id}", ".waypoints", text, field, **kw)


def yaml_case(id: str, mutate: Callable[[dict[str, Any]], Any], field: str, **kw: Any) -> Case:
    def text() -> str:
        doc = copy.deepcopy(TINY_MISSION)
        replaced = mutate(doc)
        return replaced if isinstance(replaced, str) else yaml.safe_dump(doc)
    return Case(f"yaml-{id}", ".yaml", text, field, **kw)


def items(doc: dict[str, Any]) -> list[dict[str, Any]]:
    return doc["mission"]["items"]


def setitem(obj: Any, key: Any, value: Any) -> None:
    obj[key] = value


def wpl_set(line: int, index: int, value: str) -> Callable[[list[list[str]]], None]:
    return lambda lines: setitem(lines[line], index, value)


def without_home_line(lines: list[list[str]]) -> list[list[str]]:
    """The file as MAVProxy's ``wp save`` writes a PX4 mission: no home line, seq from 0."""
    del lines[1]
    for seq, fields in enumerate(lines[1:]):
        fields[0] = str(seq)
    return lines


def polygon(doc: dict[str, Any]) -> dict[str, Any]:
    return doc["geoFence"]["polygons"][0]


def circle(doc: dict[str, Any], radius: Any) -> None:
    doc["geoFence"]["circles"] = [{"inclusion": True, "version": 1,
                                   "circle": {"center": [47.3977, 8.5456], "radius": radius}}]


def deep(depth: int, open_: str, close: str) -> str:
    return open_ * depth + close * depth


PLAN_CASES = [
    plan_case("not-json", lambda d: "{", "not valid JSON"),
    plan_case("truncated", lambda d: json.dumps(d)[:200], "not valid JSON"),
    plan_case("empty-file", lambda d: "", "not valid JSON"),
    plan_case("deeply-nested", lambda d: deep(100_000, "[", "]"), "nested too deeply"),
    plan_case("deeply-nested-object", lambda d: '{"a":' * 50_000 + "1" + "}" * 50_000, "nested too deeply"),
    plan_case("top-level-array", lambda d: "[]", "expected an object"),
    plan_case("file-type", lambda d: setitem(d, "fileType", "Mission"), "fileType"),
    plan_case("version", lambda d: setitem(d, "version", 2), "version"),
    plan_case("no-mission", lambda d: d.pop("mission"), "missing key 'mission'"),
    plan_case("no-mission-items", lambda d: d["mission"].pop("items"), "missing key 'items'"),
    plan_case("items-not-a-list", lambda d: setitem(d["mission"], "items", {}), "mission.items: expected an array"),
    plan_case("item-not-an-object", lambda d: setitem(items(d), 1, 5), "mission.items[1]: expected an object"),
    plan_case("complex-item", lambda d: setitem(items(d)[1], "type", "ComplexItem"), "ComplexItem"),
    plan_case("no-command", lambda d: items(d)[1].pop("command"), "missing key 'command'"),
    plan_case("command-string", lambda d: setitem(items(d)[1], "command", "16"), "mission.items[1].command"),
    plan_case("command-negative", lambda d: setitem(items(d)[1], "command", -1), "command -1"),
    plan_case("command-beyond-uint16", lambda d: setitem(items(d)[1], "command", 70000), "command 70000"),
    plan_case("command-unknown", lambda d: setitem(items(d)[1], "command", 9999), "command 9999"),
    plan_case("frame-unknown", lambda d: setitem(items(d)[1], "frame", 99), "frame"),
    plan_case("frame-local", lambda d: setitem(items(d)[1], "frame", 1), "frame"),
    plan_case("autocontinue-2", lambda d: setitem(items(d)[1], "autoContinue", 2), "autoContinue"),
    plan_case("six-params", lambda d: items(d)[1]["params"].pop(), "params"),
    plan_case("param-string", lambda d: setitem(items(d)[1]["params"], 0, "1"), "params[0]"),
    plan_case("lat-300", lambda d: setitem(items(d)[1]["params"], 4, 300.0), "latitude 300"),
    plan_case("lat-minus-91", lambda d: setitem(items(d)[1]["params"], 4, -91.0), "latitude -91"),
    plan_case("lon-400", lambda d: setitem(items(d)[1]["params"], 5, 400.0), "longitude 400"),
    plan_case("alt-1e39", lambda d: setitem(items(d)[1]["params"], 6, 1e39), "altitude (z) 1e+39"),
    plan_case("alt-null", lambda d: setitem(items(d)[1]["params"], 6, None), "altitude (z) is NaN"),
    plan_case("hold-1e300", lambda d: setitem(items(d)[1]["params"], 0, 1e300), "param1 1e+300"),
    plan_case("radius-1e39", lambda d: setitem(items(d)[1]["params"], 1, -1e39), "param2 -1e+39"),
    plan_case("hold-null", lambda d: setitem(items(d)[1]["params"], 0, None), "param1 is NaN"),
    raw_plan_case("lat-1e999", "47.3978357", "1e999", "latitude inf"),
    raw_plan_case("alt-1e999", "10.37]", "1e999]", "altitude (z) inf"),
    raw_plan_case("bare-nan", "10.37]", "NaN]", "bare NaN"),
    raw_plan_case("huge-integer", "10.37]", "1" + "0" * 400 + "]", "too large"),
    plan_case("home-lat-95", lambda d: setitem(d["mission"]["plannedHomePosition"], 0, 95.0),
              "plannedHomePosition: latitude 95"),
    plan_case("home-two-numbers", lambda d: d["mission"]["plannedHomePosition"].pop(), "plannedHomePosition"),
    plan_case("home-alt-1e39", lambda d: setitem(d["mission"]["plannedHomePosition"], 2, 1e39),
              "plannedHomePosition: altitude"),
    plan_case("fence-lat-500", lambda d: setitem(polygon(d)["polygon"][1], 0, 500.0), "latitude 500"),
    plan_case("fence-two-vertices", lambda d: setitem(polygon(d), "polygon", polygon(d)["polygon"][:2]),
              "at least 3 vertices"),
    plan_case("fence-vertex-one-number", lambda d: polygon(d)["polygon"][0].pop(), "polygon[0]"),
    plan_case("fence-inclusion-string", lambda d: setitem(polygon(d), "inclusion", "yes"), "inclusion"),
    plan_case("circle-radius-1e40", lambda d: circle(d, 1e40), "circle radius"),
    plan_case("circle-radius-negative", lambda d: circle(d, -5.0), "circle radius"),
    plan_case("circle-radius-zero", lambda d: circle(d, 0), "circle radius"),
    plan_case("no-geofence", lambda d: d.pop("geoFence"), "geoFence"),
    plan_case("geofence-version", lambda d: setitem(d["geoFence"], "version", 3), "geoFence.version"),
    plan_case("rally-alt-1e39", lambda d: setitem(d["rallyPoints"]["points"][0], 2, 1e39), "altitude"),
    plan_case("rally-lat-100", lambda d: setitem(d["rallyPoints"]["points"][0], 0, 100.0), "latitude 100"),
    plan_case("rally-two-numbers", lambda d: d["rallyPoints"]["points"][0].pop(), "rallyPoints.points[0]"),
    plan_case("items-empty", lambda d: setitem(d["mission"], "items", []), "no mission items",
              export_to=".waypoints"),
    plan_case("items-empty-no-fence", lambda d: (setitem(d["mission"], "items", []),
                                                 setitem(d["geoFence"], "polygons", [])), "no mission items"),
    Case("plan-not-utf8", ".plan", lambda: b"\xff\xfe{}", "not UTF-8"),
]

WPL_CASES = [
    wpl_case("no-header", lambda lines: lines.pop(0), "first line"),
    wpl_case("header-100", lambda lines: setitem(lines, 0, ["QGC WPL 100"]), "first line"),
    wpl_case("only-header", lambda lines: lines.__delitem__(slice(1, None)), "no home line"),
    wpl_case("only-home", lambda lines: lines.__delitem__(slice(2, None)), "no mission items"),
    wpl_case("eleven-fields", lambda lines: lines[3].pop(), "expected 12 fields"),
    wpl_case("thirteen-fields", lambda lines: lines[3].append("1"), "expected 12 fields"),
    wpl_case("param-text", wpl_set(3, 4, "hold"), "field 5 (param1)"),
    wpl_case("seq-float", wpl_set(3, 0, "2.5"), "field 1 (seq)"),
    wpl_case("seq-gap", wpl_set(3, 0, "7"), "seq 7 out of order"),
    wpl_case("autocontinue-300", wpl_set(3, 11, "300"), "autocontinue 300"),
    wpl_case("autocontinue-minus-1", wpl_set(3, 11, "-1"), "autocontinue -1"),
    wpl_case("current-5", wpl_set(3, 1, "5"), "current 5"),
    wpl_case("frame-99", wpl_set(3, 2, "99"), "frame"),
    wpl_case("command-70000", wpl_set(3, 3, "70000"), "command 70000"),
    wpl_case("command-minus-1", wpl_set(3, 3, "-1"), "command -1"),
    wpl_case("command-9999", wpl_set(3, 3, "9999"), "command 9999"),
    wpl_case("lat-300", wpl_set(3, 8, "300"), "latitude 300"),
    wpl_case("lon-400", wpl_set(3, 9, "400"), "longitude 400"),
    wpl_case("lat-nan", wpl_set(3, 8, "nan"), "latitude nan"),
    wpl_case("lat-1e308", wpl_set(3, 8, "1e308"), "latitude 1e+308"),
    wpl_case("alt-inf", wpl_set(3, 10, "inf"), "altitude (z) inf"),
    wpl_case("alt-nan", wpl_set(3, 10, "nan"), "altitude (z) is NaN"),
    wpl_case("alt-1e39", wpl_set(3, 10, "1e39"), "altitude (z) 1e+39"),
    wpl_case("hold-1e300", wpl_set(3, 4, "1e300"), "param1 1e+300"),
    wpl_case("hold-nan", wpl_set(3, 4, "nan"), "param1 is NaN"),
    wpl_case("speed-inf", wpl_set(4, 5, "inf"), "param2 inf"),
    wpl_case("mission-frame-x-beyond-int32", wpl_set(4, 8, "1e10"), "int32"),
    wpl_case("home-lat-95", wpl_set(1, 8, "95"), "latitude 95"),
    wpl_case("home-comment-lat-95", lambda lines: lines.insert(1, ["# planned home (not a mission item): 95 8 488"]),
             "planned home: latitude 95"),
    # A PX4 mission as MAVProxy saves it (no home line) is refused for ArduPilot, which would overwrite seq 0.
    wpl_case("mavproxy-px4-for-ardupilot", lambda lines: without_home_line(lines), "not a home line",
             args=("--autopilot", "ardupilot")),
    Case("wpl-not-utf8", ".waypoints", lambda: b"QGC WPL 110\n\xff\n", "not UTF-8"),
]

YAML_CASES = [
    yaml_case("home-lat-200", lambda d: setitem(d["home"], "lat_deg", 200.0), "home.lat_deg"),
    yaml_case("home-lon-minus-400", lambda d: setitem(d["home"], "lon_deg", -400.0), "home.lon_deg"),
    yaml_case("home-alt-nan", lambda d: setitem(d["home"], "alt_amsl_m", float("nan")), "home.alt_amsl_m"),
    yaml_case("home-alt-1e39", lambda d: setitem(d["home"], "alt_amsl_m", 1e39), "planned home: altitude"),
    yaml_case("cruise-inf", lambda d: setitem(d["vehicle"], "cruise_speed_m_s", float("inf")),
              "vehicle.cruise_speed_m_s"),
    yaml_case("speeds-1e39", lambda d: d["vehicle"].update(cruise_speed_m_s=1e39, max_speed_m_s=1e39),
              "param2 1e+39"),
    yaml_case("accel-1e300", lambda d: setitem(d["vehicle"], "max_accel_m_s2", 1e300), "vehicle.max_accel_m_s2"),
    yaml_case("acceptance-1e39", lambda d: setitem(d["vehicle"], "acceptance_radius_m", 1e39), "param2 1e+39"),
    yaml_case("loiter-time-1e39", lambda d: d["mission"].update(end="loiter", loiter_time_s=1e39), "param1 1e+39"),
    yaml_case("population-1e9", lambda d: setitem(d, "planner", {"algorithm": "mgso", "population": 10**9}),
              "planner.population 1000000000"),
    yaml_case("iterations-1e9", lambda d: setitem(d, "planner", {"algorithm": "pso", "iterations": 10**9}),
              "planner.iterations 1000000000"),
    yaml_case("seed-negative", lambda d: setitem(d["planner"], "seed", -5), "planner.seed"),
    yaml_case("grid-step-tiny", lambda d: setitem(d["grid"], "step_m", 0.001), "max_memory_mb"),
    yaml_case("bounds-inf", lambda d: setitem(d["bounds"]["max"], 0, float("inf")), "bounds"),
    yaml_case("start-nan", lambda d: setitem(d["start"], 0, float("nan")), "start"),
    yaml_case("box-inf", lambda d: setitem(d["obstacles"][0]["max"], 2, float("inf")), "obstacles.0"),
    yaml_case("unknown-key", lambda d: setitem(d["vehicle"], "max_speed", 3.0), "vehicle.max_speed"),
    yaml_case("autopilot-unknown", lambda d: setitem(d["mission"], "autopilot", "inav"), "mission.autopilot"),
    yaml_case("deeply-nested", lambda d: "name: " + deep(100_000, "[", "]"), "nested too deeply"),
    yaml_case("not-a-mapping", lambda d: "- 1\n- 2\n", "YAML mapping"),
    yaml_case("empty-file", lambda d: "", "YAML mapping"),
    yaml_case("syntax-error", lambda d: "name: [unclosed\n", "not valid YAML"),
    Case("yaml-not-utf8", ".yaml", lambda: b"name: \xff\n", "not UTF-8"),
]

PATH_CASES = [
    Case("path-fifo", ".plan", lambda: "", "a FIFO", special="fifo"),
    Case("path-directory", ".waypoints", lambda: "", "a directory", special="dir"),
    Case("path-device", ".yaml", lambda: "", "a device", special="device"),
    Case("path-missing", ".plan", lambda: "", "No such file", special="missing"),
]

CASES = PLAN_CASES + WPL_CASES + YAML_CASES + PATH_CASES


# ------------------------------------------------------------------------------------------------ harness

@dataclass
class Result:
    code: int | None
    out: str
    err: str
    done: bool = field(default=True)


def run_bounded(capsys: pytest.CaptureFixture[str], *argv: str) -> Result:
    """``uavgso ARGV`` in-process on a worker thread; a call still running at the deadline fails the test."""
    box: list[int] = []
    worker = threading.Thread(target=lambda: box.append(main(list(argv))), daemon=True)
    worker.start()
    worker.join(DEADLINE_S)
    out, err = capsys.readouterr()
    assert not worker.is_alive(), f"uavgso {' '.join(argv)} still running after {DEADLINE_S} s: {err[-300:]}"
    return Result(box[0] if box else None, out, err)


def one_error_line(err: str) -> str:
    assert "Traceback" not in err, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith("uavgso"), lines[0]
    return lines[0]


def materialise(case: Case, directory: Path) -> Path:
    path = directory / f"{case.id}{case.suffix}"
    if case.special == "fifo":
        os.mkfifo(path)
    elif case.special == "dir":
        path.mkdir()
    elif case.special == "device":
        path.symlink_to(os.devnull)
    elif case.special is None:
        text = case.text()
        (path.write_bytes if isinstance(text, bytes) else path.write_text)(text)  # type: ignore[operator]
    return path


def snapshot(vehicle: FakeAutopilot) -> str:
    """The vehicle's stored lists, comparable (NaN included)."""
    return repr({MissionType(kind).name: items for kind, items in sorted(vehicle.state.lists.items())})


@pytest.fixture(scope="module")
def vehicle(tmp_path_factory: pytest.TempPathFactory):
    """One fake PX4 vehicle for every case, holding a known mission: the valid base files were exported
    and uploaded to it first (exit 0: each mutation alone is what the cases refuse)."""
    directory = tmp_path_factory.mktemp("bases")
    bases = {".plan": json.dumps(base_plan_doc()),
             ".waypoints": "\n".join("\t".join(f) for f in base_wpl_lines()) + "\n",
             ".yaml": yaml.safe_dump(TINY_MISSION)}
    with FakeAutopilot("px4") as fake:
        for suffix, text in bases.items():
            path = directory / f"base{suffix}"
            path.write_text(text)
            assert main(["export", str(path), "-o", str(directory / f"out{suffix}.plan")]) == 0
            assert main(["upload", str(path), "--connection", fake.gcs_address, "--timeout-s", "10"]) == 0
        assert fake.state.lists[MissionType.MISSION] and fake.state.lists[MissionType.FENCE]
        yield fake


def test_there_are_at_least_60_cases_with_unique_ids():
    assert len(CASES) >= 60
    assert len({case.id for case in CASES}) == len(CASES)


@pytest.mark.parametrize("case", CASES, ids=lambda case: case.id)
def test_export_and_upload_refuse_with_one_line_and_leave_the_vehicle_as_it_was(case, vehicle, tmp_path, capsys):
    path = materialise(case, tmp_path)
    capsys.readouterr()
    output = tmp_path / f"out{case.export_to}"
    exported = run_bounded(capsys, "export", str(path), "-o", str(output), *case.args)
    assert exported.code == 2, exported.err
    assert case.field in one_error_line(exported.err)
    assert not output.exists()

    before = snapshot(vehicle)
    uploaded = run_bounded(capsys, "upload", str(path), "--connection", vehicle.gcs_address, "--timeout-s", "5",
                           *case.args)
    assert uploaded.code == 2, uploaded.err
    assert case.field in one_error_line(uploaded.err) and uploaded.out == ""
    assert snapshot(vehicle) == before
