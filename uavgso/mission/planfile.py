"""QGroundControl ``.plan`` files (JSON): write a MissionPlan, read one back.

What is written is what QGC writes: SimpleItems with the *non-INT* frame ids (3 relative, 0 AMSL, 2
mission, 10 terrain), params as 7 numbers with lat/lon in plain degrees and NaN as ``null`` (a bare
``NaN`` is not JSON and MAVSDK rejects it), the fence as polygons/circles and rally points as
``[lat, lon, alt]``. The ArduPilot home item is not written as an item: ``plannedHomePosition`` holds
home, and QGC and MAVSDK put it back at seq 0 for ArduPilot, as :func:`read_plan` does.
``MissionPlan.metadata`` (JSON-safe values only) goes under an extra top-level ``"uavgso"`` key, which
QGC and MAVSDK ignore.

Reading maps the frames back to the INT ids (3/0/10 -> 6/5/11; 2 stays 2; 5/6/11 are accepted as
they are), ``null`` back to NaN (0 for lat/lon), renumbers seq from 0, puts current=1 on the first
flown item, rebuilds fence and rally items (fence frame GLOBAL_INT, rally frame
GLOBAL_RELATIVE_ALT_INT) and then puts every item in the autopilot's native form, as the compiler does
(``AutopilotProfile.native``: ArduPilot's plain frames, centimetre altitudes, yaw 0 for NaN). Anything
malformed, and any value MAVLink or the earth does not allow (:mod:`uavgso.mission.validate`), is a
one-line MissionFileError naming its JSON path: a file without ``mission.items``, nested too deeply for
the JSON parser, or with a latitude of 300 is refused, never read as something else.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from ..errors import MissionFileError, UsageError
from ..files import read_text_file, write_text_file
from .items import GeoPoint, MavCmd, MavFrame, MissionItem, MissionPlan, MissionType
from ..autopilot.mavlink import MAV_AUTOPILOT_GENERIC, MAV_TYPE_QUADROTOR
from ..autopilot.profiles import AutopilotProfile, profile_for, profile_for_autopilot_id, renumber
from .validate import INT32_MAX, INT32_MIN, home_problem, item_problem, lat_lon_problem, validate_plan

# Frame ids as QGC writes them in a file <-> the MISSION_ITEM_INT frames the compiler uses.
_TO_FILE_FRAME = {MavFrame.GLOBAL_RELATIVE_ALT_INT: MavFrame.GLOBAL_RELATIVE_ALT, MavFrame.GLOBAL_INT: MavFrame.GLOBAL,
                  MavFrame.GLOBAL_TERRAIN_ALT_INT: MavFrame.GLOBAL_TERRAIN_ALT, MavFrame.MISSION: MavFrame.MISSION,
                  MavFrame.GLOBAL_RELATIVE_ALT: MavFrame.GLOBAL_RELATIVE_ALT, MavFrame.GLOBAL: MavFrame.GLOBAL,
                  MavFrame.GLOBAL_TERRAIN_ALT: MavFrame.GLOBAL_TERRAIN_ALT}
_FROM_FILE_FRAME = {MavFrame.GLOBAL_RELATIVE_ALT: MavFrame.GLOBAL_RELATIVE_ALT_INT, MavFrame.GLOBAL: MavFrame.GLOBAL_INT,
                    MavFrame.GLOBAL_TERRAIN_ALT: MavFrame.GLOBAL_TERRAIN_ALT_INT, MavFrame.MISSION: MavFrame.MISSION,
                    MavFrame.GLOBAL_RELATIVE_ALT_INT: MavFrame.GLOBAL_RELATIVE_ALT_INT,
                    MavFrame.GLOBAL_INT: MavFrame.GLOBAL_INT, MavFrame.GLOBAL_TERRAIN_ALT_INT: MavFrame.GLOBAL_TERRAIN_ALT_INT}
# QGC AltitudeMode per file frame: 1 relative, 2 absolute (AMSL), 4 terrain frame.
_ALT_MODE = {MavFrame.GLOBAL_RELATIVE_ALT: 1, MavFrame.GLOBAL: 2, MavFrame.GLOBAL_TERRAIN_ALT: 4}

_FENCE_POLYGON = {MavCmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION: True, MavCmd.NAV_FENCE_POLYGON_VERTEX_EXCLUSION: False}
_FENCE_CIRCLE = {MavCmd.NAV_FENCE_CIRCLE_INCLUSION: True, MavCmd.NAV_FENCE_CIRCLE_EXCLUSION: False}

DEFAULT_HOVER_SPEED_M_S = 5.0


def file_frame(frame: int) -> int:
    """The frame id a QGC file (or a WPL line) uses for a MISSION_ITEM_INT frame (6 -> 3, 5 -> 0, ...)."""
    try:
        return int(_TO_FILE_FRAME[frame])
    except KeyError:
        raise UsageError(f"frame {frame} cannot be written to a mission file (global or mission frames only)") from None


def int_frame(frame: int) -> MavFrame:
    """The MISSION_ITEM_INT frame the compiler uses for a file frame id (3 -> 6, 0 -> 5, ...)."""
    try:
        return _FROM_FILE_FRAME[frame]
    except KeyError:
        raise ValueError(f"unsupported frame {frame} (expected one of {sorted(int(f) for f in _FROM_FILE_FRAME)})") from None


def known_command(command: int) -> int:
    """``command`` as a MavCmd member when it is one (nicer repr), else the plain integer."""
    try:
        return MavCmd(command)
    except ValueError:
        return command


def has_position(frame: int) -> bool:
    """True when x/y hold degE7 lat/lon (every supported frame but MAV_FRAME_MISSION)."""
    return frame != MavFrame.MISSION


def file_xy(frame: int, a: float, b: float) -> tuple[int, int]:
    """MISSION_ITEM_INT's x, y for a file's params 5 and 6 (lat/lon degrees in positional frames, else plain
    numbers); ValueError saying why when they are not a place on the earth or do not fit int32."""
    if has_position(frame):
        problem = lat_lon_problem(a, b)
        if problem:
            raise ValueError(problem)
        return round(a * 1e7), round(b * 1e7)
    if not all(INT32_MIN <= v <= INT32_MAX for v in (a, b)):
        raise ValueError(f"x, y {a!r}, {b!r} do not fit int32 (frame {int(frame)} has no latitude/longitude)")
    return round(a), round(b)


# ----------------------------------------------------------------------------------------------- writing

def _json_number(value: float, what: str) -> float | None:
    if math.isnan(value):
        return None
    if math.isinf(value):
        raise UsageError(f"{what} is infinite and cannot be written to a .plan file")
    return float(value)


def _lat_lon(item: MissionItem) -> tuple[float, float]:
    return item.x / 1e7, item.y / 1e7


def _simple_item(item: MissionItem, jump_id: int) -> dict[str, Any]:
    what = f"mission item {item.seq} (command {item.command})"
    frame = file_frame(item.frame)
    if has_position(frame):
        lat, lon = _lat_lon(item)
    else:
        lat, lon = float(item.x), float(item.y)
    params = [_json_number(v, what) for v in (item.param1, item.param2, item.param3, item.param4)]
    params += [lat, lon, _json_number(item.z, what)]
    out: dict[str, Any] = {"type": "SimpleItem", "autoContinue": bool(item.autocontinue), "command": int(item.command),
                           "doJumpId": jump_id, "frame": frame, "params": params}
    if frame in _ALT_MODE:
        out.update({"AMSLAltAboveTerrain": None, "Altitude": params[6], "AltitudeMode": _ALT_MODE[frame]})
    return out


def _geofence(fence: Sequence[MissionItem]) -> dict[str, Any]:
    """Fence items -> QGC geoFence: consecutive polygon vertices (param1 = count) and circles."""
    polygons: list[dict[str, Any]] = []
    circles: list[dict[str, Any]] = []
    i = 0
    while i < len(fence):
        item = fence[i]
        if item.command in _FENCE_POLYGON:
            count = int(item.param1)
            vertices = fence[i:i + count]
            if count < 3 or len(vertices) < count or any(v.command != item.command for v in vertices):
                raise UsageError(f"fence item {item.seq}: polygon of {count} vertices is broken")
            polygons.append({"inclusion": _FENCE_POLYGON[item.command], "version": 1,
                             "polygon": [list(_lat_lon(v)) for v in vertices]})
            i += count
        elif item.command in _FENCE_CIRCLE:
            circles.append({"inclusion": _FENCE_CIRCLE[item.command], "version": 1,
                            "circle": {"center": list(_lat_lon(item)), "radius": float(item.param1)}})
            i += 1
        else:
            raise UsageError(f"fence item {item.seq}: command {item.command} cannot be written to a .plan file")
    return {"version": 2, "polygons": polygons, "circles": circles}


def _rally(rally: Sequence[MissionItem]) -> dict[str, Any]:
    points = []
    for item in rally:
        if item.command != MavCmd.NAV_RALLY_POINT:
            raise UsageError(f"rally item {item.seq}: command {item.command} is not a rally point")
        points.append([*_lat_lon(item), _json_number(item.z, f"rally item {item.seq}")])
    return {"version": 2, "points": points}


def _json_safe_metadata(metadata: dict[str, object]) -> dict[str, object]:
    """The metadata entries that survive strict JSON (no NaN, no custom objects)."""
    safe = {}
    for key, value in metadata.items():
        try:
            json.dumps(value, allow_nan=False)
        except (TypeError, ValueError, RecursionError):
            continue
        safe[str(key)] = value
    return safe


def _hover_speed(plan: MissionPlan) -> float:
    speed = plan.metadata.get("cruise_speed_m_s")
    if isinstance(speed, (int, float)) and math.isfinite(speed) and speed > 0:
        return float(speed)
    for item in plan.mission:
        if item.command == MavCmd.DO_CHANGE_SPEED and item.param2 > 0:
            return float(item.param2)
    return DEFAULT_HOVER_SPEED_M_S


def plan_to_json(plan: MissionPlan) -> str:
    """The plan as QGC ``.plan`` JSON text (strict JSON: NaN is written as null)."""
    profile = profile_for(plan.autopilot)
    if plan.home is None:
        raise UsageError("a .plan file needs the planned home position, and this plan has none (a PX4 "
                         ".waypoints file as MAVProxy saves it has no home line)")
    speed = _hover_speed(plan)
    items = profile.without_home_item(plan.mission)
    doc: dict[str, Any] = {
        "fileType": "Plan",
        "version": 1,
        "groundStation": "uavgso",
        "mission": {
            "version": 2,
            "firmwareType": profile.mav_autopilot,
            "vehicleType": MAV_TYPE_QUADROTOR,
            "cruiseSpeed": speed,
            "hoverSpeed": speed,
            "globalPlanAltitudeMode": 1,
            "plannedHomePosition": [float(plan.home.lat_deg), float(plan.home.lon_deg), float(plan.home.alt_m)],
            "items": [_simple_item(item, i + 1) for i, item in enumerate(items)],
        },
        "geoFence": _geofence(plan.fence),
        "rallyPoints": _rally(plan.rally),
    }
    metadata = _json_safe_metadata(dict(plan.metadata))
    if metadata:
        doc["uavgso"] = metadata
    return json.dumps(doc, indent=4, allow_nan=False) + "\n"


def write_plan(plan: MissionPlan, path: str | Path) -> Path:
    """Write ``plan`` as a QGC ``.plan`` file; returns the path."""
    return write_text_file(path, plan_to_json(plan), "plan file")


# ----------------------------------------------------------------------------------------------- reading

class _Bad(Exception):
    """A problem in the file, with the JSON path where it is (turned into one MissionFileError line)."""


def _reject_constant(name: str) -> float:
    raise _Bad(f"bare {name} is not valid JSON (write null)")


def _get(obj: dict[str, Any], key: str, where: str) -> Any:
    if key not in obj:
        raise _Bad(f"{where}: missing key {key!r}")
    return obj[key]


def _dict(value: Any, where: str) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise _Bad(f"{where}: expected an object")
    return value


def _list(value: Any, where: str) -> list[Any]:
    if not isinstance(value, list):
        raise _Bad(f"{where}: expected an array")
    return value


def _number(value: Any, where: str, *, null: float | None = None) -> float:
    if value is None and null is not None:
        return null
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _Bad(f"{where}: expected a number, got {json.dumps(value)[:40]}")
    try:
        return float(value)
    except OverflowError:
        raise _Bad(f"{where}: {str(value)[:20]}... is too large for a number") from None


def _int(value: Any, where: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise _Bad(f"{where}: expected an integer, got {json.dumps(value)}")
    return value


def _version(obj: dict[str, Any], expected: int, where: str) -> None:
    found = _get(obj, "version", where)
    if found != expected:
        raise _Bad(f"{where}.version: expected {expected}, got {json.dumps(found)}")


def _latlon(value: Any, where: str, n: int = 2) -> list[float]:
    values = _list(value, where)
    if len(values) != n:
        raise _Bad(f"{where}: expected {n} numbers, got {len(values)}")
    return [_number(v, f"{where}[{i}]") for i, v in enumerate(values)]


def _degE7(lat: float, lon: float, where: str) -> tuple[int, int]:
    """Latitude/longitude in degrees as degE7 integers, refused when they are not a place on the earth."""
    try:
        return file_xy(MavFrame.GLOBAL_INT, lat, lon)
    except ValueError as exc:
        raise _Bad(f"{where}: {exc}") from None


def _checked(item: MissionItem, where: str, profile: AutopilotProfile) -> MissionItem:
    problem = item_problem(item, MissionType(item.mission_type), profile)
    if problem:
        raise _Bad(f"{where}: {problem}")
    return item


def _read_item(raw: Any, where: str, profile: AutopilotProfile) -> MissionItem:
    raw = _dict(raw, where)
    kind = _get(raw, "type", where)
    if kind == "ComplexItem":
        raise _Bad(f"{where}: ComplexItem ({raw.get('complexItemType', '?')}) is not supported; "
                   "convert it to simple waypoints in QGroundControl")
    if kind != "SimpleItem":
        raise _Bad(f"{where}.type: expected 'SimpleItem', got {json.dumps(kind)}")
    command = _int(_get(raw, "command", where), f"{where}.command")
    try:
        frame = int_frame(_int(_get(raw, "frame", where), f"{where}.frame"))
    except ValueError as exc:
        raise _Bad(f"{where}.frame: {exc}") from None
    auto = _get(raw, "autoContinue", where)
    if not isinstance(auto, (bool, int)) or auto not in (0, 1):
        raise _Bad(f"{where}.autoContinue: expected true or false, got {json.dumps(auto)}")
    params = _list(_get(raw, "params", where), f"{where}.params")
    if len(params) != 7:
        raise _Bad(f"{where}.params: expected 7 values, got {len(params)}")
    p = [_number(v, f"{where}.params[{i}]", null=math.nan) for i, v in enumerate(params)]
    try:
        x, y = file_xy(frame, *(0.0 if math.isnan(v) else v for v in p[4:6]))
    except ValueError as exc:
        raise _Bad(f"{where}.params[4:6]: {exc}") from None
    item = MissionItem(seq=0, frame=frame, command=known_command(command), param1=p[0], param2=p[1], param3=p[2],
                       param4=p[3], x=x, y=y, z=p[6], autocontinue=int(auto))
    return _checked(item, where, profile)


def _fence_item(command: int, lat: float, lon: float, param1: float, where: str,
                profile: AutopilotProfile) -> MissionItem:
    x, y = _degE7(lat, lon, where)
    item = MissionItem(seq=0, frame=MavFrame.GLOBAL_INT, command=command, param1=param1, param2=0.0, param3=0.0,
                       param4=0.0, x=x, y=y, z=0.0, autocontinue=0, mission_type=MissionType.FENCE)
    return _checked(item, where, profile)


def _inclusion(shape: dict, where: str) -> bool:
    inclusion = _get(shape, "inclusion", where)
    if not isinstance(inclusion, bool):
        raise _Bad(f"{where}.inclusion: expected true or false")
    return inclusion


def _read_fence(raw: Any, profile: AutopilotProfile) -> Iterator[MissionItem]:
    fence = _dict(raw, "geoFence")
    _version(fence, 2, "geoFence")
    for i, poly in enumerate(_list(fence.get("polygons", []), "geoFence.polygons")):
        where = f"geoFence.polygons[{i}]"
        poly = _dict(poly, where)
        inclusion = _inclusion(poly, where)
        vertices = _list(_get(poly, "polygon", where), f"{where}.polygon")
        if len(vertices) < 3:
            raise _Bad(f"{where}.polygon: a polygon needs at least 3 vertices, got {len(vertices)}")
        command = (MavCmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION if inclusion
                   else MavCmd.NAV_FENCE_POLYGON_VERTEX_EXCLUSION)
        for j, vertex in enumerate(vertices):
            lat, lon = _latlon(vertex, f"{where}.polygon[{j}]")
            yield _fence_item(command, lat, lon, float(len(vertices)), f"{where}.polygon[{j}]", profile)
    for i, circ in enumerate(_list(fence.get("circles", []), "geoFence.circles")):
        where = f"geoFence.circles[{i}]"
        circ = _dict(circ, where)
        inclusion = _inclusion(circ, where)
        body = _dict(_get(circ, "circle", where), f"{where}.circle")
        lat, lon = _latlon(_get(body, "center", f"{where}.circle"), f"{where}.circle.center")
        radius = _number(_get(body, "radius", f"{where}.circle"), f"{where}.circle.radius")
        command = MavCmd.NAV_FENCE_CIRCLE_INCLUSION if inclusion else MavCmd.NAV_FENCE_CIRCLE_EXCLUSION
        yield _fence_item(command, lat, lon, radius, f"{where}.circle", profile)


def _read_rally(raw: Any, profile: AutopilotProfile) -> Iterator[MissionItem]:
    rally = _dict(raw, "rallyPoints")
    _version(rally, 2, "rallyPoints")
    for i, point in enumerate(_list(rally.get("points", []), "rallyPoints.points")):
        where = f"rallyPoints.points[{i}]"
        lat, lon, alt = _latlon(point, where, 3)
        x, y = _degE7(lat, lon, where)
        item = MissionItem(seq=0, frame=MavFrame.GLOBAL_RELATIVE_ALT_INT, command=MavCmd.NAV_RALLY_POINT,
                           param4=0.0, x=x, y=y, z=alt, autocontinue=0, mission_type=MissionType.RALLY)
        yield _checked(item, where, profile)


def _with_first_current(items: Sequence[MissionItem]) -> tuple[MissionItem, ...]:
    """Renumbered from 0, current=1 on the first item only (a file does not store ``current``)."""
    return tuple(replace(item, current=1 if i == 0 else 0) for i, item in enumerate(renumber(items)))


def _autopilot_name(mission: dict[str, Any], override: str | None) -> str:
    if override is not None:
        return profile_for(override).name
    firmware = _int(_get(mission, "firmwareType", "mission"), "mission.firmwareType")
    if firmware == MAV_AUTOPILOT_GENERIC:  # read as PX4 (no home item at seq 0)
        return "px4"
    try:
        return profile_for_autopilot_id(firmware).name
    except UsageError as exc:
        raise _Bad(f"mission.firmwareType: {exc}") from None


def _parse(doc: Any, autopilot: str | None) -> MissionPlan:
    doc = _dict(doc, "(top level)")
    file_type = _get(doc, "fileType", "(top level)")
    if file_type != "Plan":
        raise _Bad(f"fileType: expected 'Plan', got {json.dumps(file_type)}")
    _version(doc, 1, "(top level)")
    mission = _dict(_get(doc, "mission", "(top level)"), "mission")
    _version(mission, 2, "mission")
    name = _autopilot_name(mission, autopilot)
    profile = profile_for(name)
    lat, lon, alt = _latlon(_get(mission, "plannedHomePosition", "mission"), "mission.plannedHomePosition", 3)
    home = GeoPoint(lat, lon, alt)
    problem = home_problem(home)
    if problem:
        raise _Bad(f"mission.plannedHomePosition: {problem}")
    raw_items = _list(_get(mission, "items", "mission"), "mission.items")
    items = [_read_item(raw, f"mission.items[{i}]", profile) for i, raw in enumerate(raw_items)]
    mission_items = profile.with_home_item(_with_first_current(items), home)
    fence = _with_first_current(list(_read_fence(_get(doc, "geoFence", "(top level)"), profile)))
    rally = _with_first_current(list(_read_rally(_get(doc, "rallyPoints", "(top level)"), profile)))
    mission_items, fence, rally = (tuple(profile.native(item) for item in items)
                                   for items in (mission_items, fence, rally))
    meta = doc.get("uavgso", {})
    metadata = dict(meta) if isinstance(meta, dict) else {}
    return MissionPlan(mission=mission_items, fence=fence, rally=rally, home=home, autopilot=name, metadata=metadata)


def plan_from_json(text: str, *, autopilot: str | None = None, source: str = "<plan>") -> MissionPlan:
    """Parse ``.plan`` JSON text; ``autopilot`` overrides the file's firmwareType (0 = generic reads as PX4).
    The plan is validated (:func:`uavgso.mission.validate.validate_plan`)."""
    try:
        doc = json.loads(text, parse_constant=_reject_constant)
        plan = _parse(doc, autopilot)
    except json.JSONDecodeError as exc:
        raise MissionFileError(f"{source}: not valid JSON (line {exc.lineno}, column {exc.colno}: {exc.msg})") from None
    except RecursionError:
        raise MissionFileError(f"{source}: not a plan file (JSON nested too deeply to read)") from None
    except _Bad as exc:
        raise MissionFileError(f"{source}: {exc}") from None
    return validate_plan(plan, source)


def read_plan(path: str | Path, *, autopilot: str | None = None) -> MissionPlan:
    """Read a QGC ``.plan`` file (SimpleItems only) into a MissionPlan."""
    return plan_from_json(read_text_file(path, "plan file"), autopilot=autopilot, source=str(path))
