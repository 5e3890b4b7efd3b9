"""What MAVLink and the earth allow in a mission, checked before a file is written or a byte is sent.

Every :class:`MissionPlan` that ``export`` writes or ``upload`` sends passes :func:`validate_plan` first
(``uavgso.mission.source`` calls it for mission YAML, ``.plan`` and ``.waypoints`` alike), so a value a
vehicle cannot hold never reaches a link, where it would be refused mid-transfer (after part of the list
has replaced the vehicle's) or, worse, stored. The first problem is a one-line MissionFileError (exit 2)
naming the list, the item (its seq as uploaded: ArduPilot's seq 0 is home) and the field.

Per item (MISSION_ITEM_INT):

* ``seq`` counts from 0 without gaps (uint16), ``mission_type`` is the list's;
* ``frame`` is a MAV_FRAME and ``command`` a MAV_CMD that MAVLink defines (pymavlink's ``all`` dialect,
  the union of every dialect: a command id no dialect defines is refused, not sent);
* ``current`` and ``autocontinue`` are 0 or 1;
* in a global frame ``x``/``y`` are degE7 latitude in [-90, 90] and longitude in [-180, 180] (which always
  fit int32); in other frames they are int32;
* ``param1``..``param4`` and ``z`` are finite float32 values, or NaN where MAVLink gives NaN a meaning
  ("NaN to use the current yaw") or the param is empty/reserved, and the autopilot accepts it (ArduPilot
  only in param4 of a few commands: ``AutopilotProfile.nan_params``); a located command's altitude is
  never NaN, and ArduPilot's fits its int32 centimetres (``AutopilotProfile.max_alt_m``).

Per list: fence lists hold fence commands only (polygons as runs of exactly ``param1`` >= 3 vertices of
one kind, circles with a finite radius > 0), rally lists rally points only, the mission list neither; no
list is longer than MAVLink's 16-bit count. The planned home has a valid latitude/longitude and a finite
float32 altitude.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from ..autopilot.mavlink import GLOBAL_FRAMES
from ..autopilot.profiles import AutopilotProfile, profile_for
from ..errors import MissionFileError
from .items import GeoPoint, MavCmd, MissionItem, MissionPlan, MissionType

FLOAT32_MAX = float(np.finfo(np.float32).max)
INT32_MIN, INT32_MAX = -2**31, 2**31 - 1
UINT16_MAX = 2**16 - 1

FENCE_COMMANDS = frozenset({MavCmd.NAV_FENCE_RETURN_POINT, MavCmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                            MavCmd.NAV_FENCE_POLYGON_VERTEX_EXCLUSION, MavCmd.NAV_FENCE_CIRCLE_INCLUSION,
                            MavCmd.NAV_FENCE_CIRCLE_EXCLUSION})
_POLYGON = frozenset({MavCmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION, MavCmd.NAV_FENCE_POLYGON_VERTEX_EXCLUSION})
_CIRCLE = frozenset({MavCmd.NAV_FENCE_CIRCLE_INCLUSION, MavCmd.NAV_FENCE_CIRCLE_EXCLUSION})
_LIST_NAMES = {MissionType.MISSION: "mission", MissionType.FENCE: "fence", MissionType.RALLY: "rally"}


class _Invalid(Exception):
    """One problem with one item (the caller adds which item)."""


@functools.cache
def _enums() -> dict[str, dict[int, Any]]:
    """MAV_CMD and MAV_FRAME of pymavlink's ``all`` dialect, without the ``*_ENUM_END`` markers."""
    from pymavlink.dialects.v20 import all as dialect  # lazy: the mission package imports no pymavlink otherwise

    return {name: {k: v for k, v in dialect.enums[name].items() if not v.name.endswith("_ENUM_END")}
            for name in ("MAV_CMD", "MAV_FRAME")}


def command_name(command: int) -> str:
    """``NAV_WAYPOINT`` for 16; the plain number for an id MAVLink does not define."""
    entry = _enums()["MAV_CMD"].get(command)
    return entry.name.removeprefix("MAV_CMD_") if entry is not None else str(command)


def lat_lon_problem(lat: float, lon: float) -> str | None:
    """Why (lat, lon) in degrees is not a place on the earth, or None."""
    if not -90.0 <= lat <= 90.0:  # False for NaN too
        return f"latitude {lat!r} is outside [-90, 90]"
    if not -180.0 <= lon <= 180.0:
        return f"longitude {lon!r} is outside [-180, 180]"
    return None


def float32_problem(value: float, field: str, *, nan_ok: bool = False) -> str | None:
    """Why ``value`` cannot travel as the float32 ``field``, or None (NaN only when ``nan_ok``)."""
    if math.isnan(value):
        return None if nan_ok else f"{field} is NaN, which MAVLink gives no meaning here"
    if not abs(value) <= FLOAT32_MAX:
        return f"{field} {value!r} is beyond float32 (|x| <= {FLOAT32_MAX:.4g})"
    return None


def _mavlink_nan_ok(command: int, index: int) -> bool:
    """MAVLink allows NaN in param ``index`` (1..7): it says what NaN means there, or the param is unused."""
    text = (_enums()["MAV_CMD"][command].param.get(index) or "").strip().lower()
    return not text or "nan" in text or text.startswith(("empty", "reserved"))


def _has_location(command: int) -> bool:
    return bool(getattr(_enums()["MAV_CMD"][command], "has_location", True))


def _check_ids(item: MissionItem, mission_type: MissionType) -> None:
    if item.mission_type != mission_type:
        raise _Invalid(f"mission_type {item.mission_type} in the {_LIST_NAMES[mission_type]} list")
    if item.frame not in _enums()["MAV_FRAME"]:
        raise _Invalid(f"frame {item.frame} is not a MAV_FRAME")
    if not 0 <= item.command <= UINT16_MAX:
        raise _Invalid(f"command {item.command} is outside uint16 (0..{UINT16_MAX})")
    if item.command not in _enums()["MAV_CMD"]:
        raise _Invalid(f"command {item.command} is not a MAV_CMD that MAVLink defines")
    for field in ("current", "autocontinue"):
        if getattr(item, field) not in (0, 1):
            raise _Invalid(f"{field} {getattr(item, field)!r} must be 0 or 1")


def _check_values(item: MissionItem, profile: AutopilotProfile) -> None:
    located = _has_location(item.command)
    allowed = profile.nan_params
    for index in range(1, 5):
        nan_ok = _mavlink_nan_ok(item.command, index) and (allowed is None or (item.command, index) in allowed)
        problem = float32_problem(getattr(item, f"param{index}"), f"param{index}", nan_ok=nan_ok)
        if problem:
            raise _Invalid(problem)
    if item.frame in GLOBAL_FRAMES:
        problem = lat_lon_problem(item.x / 1e7, item.y / 1e7)
        if problem:
            raise _Invalid(f"{problem} (x, y = {item.x}, {item.y} degE7)")
    else:
        for field in ("x", "y"):
            if not INT32_MIN <= getattr(item, field) <= INT32_MAX:
                raise _Invalid(f"{field} {getattr(item, field)} is outside int32")
    field = "altitude (z)" if located else "z (param7)"
    problem = float32_problem(item.z, field, nan_ok=not located and _mavlink_nan_ok(item.command, 7))
    if problem:
        raise _Invalid(problem)
    if located and profile.max_alt_m is not None and abs(item.z) > profile.max_alt_m:
        raise _Invalid(f"altitude {item.z!r} m is beyond what {profile.name} stores (|z| <= {profile.max_alt_m:g} m)")


def _check_kind(item: MissionItem, mission_type: MissionType) -> None:
    if mission_type == MissionType.FENCE:
        if item.command not in FENCE_COMMANDS:
            raise _Invalid(f"command {command_name(item.command)} is not a fence command")
        if item.command in _CIRCLE and not 0 < item.param1 <= FLOAT32_MAX:
            raise _Invalid(f"circle radius (param1) {item.param1!r} must be > 0 and within float32")
    elif mission_type == MissionType.RALLY:
        if item.command != MavCmd.NAV_RALLY_POINT:
            raise _Invalid(f"command {command_name(item.command)} is not a rally point")
    elif item.command in FENCE_COMMANDS or item.command == MavCmd.NAV_RALLY_POINT:
        raise _Invalid(f"command {command_name(item.command)} belongs in the fence or rally list")


def _check_polygons(fence: Sequence[MissionItem]) -> None:
    """Each polygon is a run of exactly param1 >= 3 vertices of one kind with the same param1."""
    i = 0
    while i < len(fence):
        item = fence[i]
        if item.command not in _POLYGON:
            i += 1
            continue
        count = item.param1
        where = item_label(item, "fence")
        if not (count == int(count) and count >= 3):
            raise MissionFileError(f"{where}: vertex count (param1) {count!r} must be a whole number >= 3")
        run = fence[i:i + int(count)]
        if len(run) < count or any(v.command != item.command or v.param1 != count for v in run):
            raise MissionFileError(f"{where}: polygon of {int(count)} vertices is broken (the next {int(count)} "
                                   "fence items must be its vertices, each with that count)")
        i += int(count)


def item_problem(item: MissionItem, mission_type: MissionType, profile: AutopilotProfile) -> str | None:
    """Why MAVLink, the earth or ``profile``'s autopilot refuses ``item`` (its seq aside) in a list of
    ``mission_type``, as ``"field ...: reason"``; None when it is valid. The file readers use it to name
    the line or JSON path of a bad item."""
    try:
        _check_ids(item, mission_type)
        _check_kind(item, mission_type)
        _check_values(item, profile)
    except _Invalid as exc:
        return str(exc)
    return None


def item_label(item: MissionItem, list_name: str = "mission") -> str:
    """``mission item 3 (NAV_WAYPOINT)``: the item as messages name it."""
    known = 0 <= item.command <= UINT16_MAX and item.command in _enums()["MAV_CMD"]
    return f"{list_name} item {item.seq}" + (f" ({command_name(item.command)})" if known else "")


def validate_items(items: Sequence[MissionItem], mission_type: MissionType, profile: AutopilotProfile) -> None:
    """Raise MissionFileError for the first item of ``items`` (one list) that MAVLink or the earth refuses."""
    name = _LIST_NAMES[MissionType(mission_type)]
    if len(items) > UINT16_MAX:
        raise MissionFileError(f"{len(items)} {name} items do not fit MAVLink's 16-bit count")
    for index, item in enumerate(items):
        if item.seq != index:
            raise MissionFileError(f"{item_label(replace(item, seq=index), name)}: seq {item.seq} at position "
                                   f"{index}: seq must count from 0 without gaps")
        problem = item_problem(item, mission_type, profile)
        if problem:
            raise MissionFileError(f"{item_label(item, name)}: {problem}")
    if mission_type == MissionType.FENCE:
        _check_polygons(items)


def home_problem(home: GeoPoint) -> str | None:
    """Why ``home`` is not a place a vehicle can stand, or None."""
    return lat_lon_problem(home.lat_deg, home.lon_deg) or float32_problem(home.alt_m, "altitude")


def validate_plan(plan: MissionPlan, source: str | None = None) -> MissionPlan:
    """``plan`` unchanged when every list and the home are valid; else a one-line MissionFileError (prefixed
    with ``source``, the file it came from, when given)."""
    profile = profile_for(plan.autopilot)
    try:
        if plan.home is not None:
            problem = home_problem(plan.home)
            if problem:
                raise MissionFileError(f"planned home: {problem}")
        for mission_type, items in ((MissionType.MISSION, plan.mission), (MissionType.FENCE, plan.fence),
                                    (MissionType.RALLY, plan.rally)):
            validate_items(items, mission_type, profile)
    except MissionFileError as exc:
        raise MissionFileError(f"{source}: {exc}" if source else str(exc)) from None
    return plan


#: Why a plan without mission items is refused, by what was about to happen to it.
UPLOAD_CLEARS = "uploading it would clear the vehicle's mission (clearing a mission is `uavgso clear`)"
NOTHING_TO_WRITE = "nothing to write (a fence alone can be written to a .plan file)"


def require_mission_items(plan: MissionPlan, source: str, consequence: str) -> None:
    """Refuse a plan without mission items to fly (ArduPilot's home item aside), saying the ``consequence``
    (:data:`UPLOAD_CLEARS`, :data:`NOTHING_TO_WRITE`)."""
    if not profile_for(plan.autopilot).without_home_item(plan.mission):
        raise MissionFileError(f"{source}: the plan has no mission items; {consequence}")
