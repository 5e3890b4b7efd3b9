"""MissionItem <-> MAVLink mission messages, and MAV_MISSION_RESULT codes in plain words.

It only reads message attributes (any pymavlink message class, MAVLink 1 or 2), so the client and the fake share it.
"""

from __future__ import annotations

import math
from typing import Any

from ..autopilot.mavlink import GLOBAL_FRAMES, LOCAL_FRAMES
from ..mission.items import MavMissionResult, MissionItem, MissionType


_RESULT_WORDS = {
    MavMissionResult.ACCEPTED: "accepted",
    MavMissionResult.ERROR: "an unspecified error",
    MavMissionResult.UNSUPPORTED_FRAME: "a coordinate frame the vehicle does not support",
    MavMissionResult.UNSUPPORTED: "a command the vehicle does not support",
    MavMissionResult.NO_SPACE: "more items than the vehicle can store",
    MavMissionResult.INVALID: "an invalid parameter value",
    MavMissionResult.INVALID_PARAM1: "an invalid param1",
    MavMissionResult.INVALID_PARAM2: "an invalid param2",
    MavMissionResult.INVALID_PARAM3: "an invalid param3",
    MavMissionResult.INVALID_PARAM4: "an invalid param4",
    MavMissionResult.INVALID_PARAM5_X: "an invalid param5 (x, latitude)",
    MavMissionResult.INVALID_PARAM6_Y: "an invalid param6 (y, longitude)",
    MavMissionResult.INVALID_PARAM7: "an invalid param7 (z, altitude)",
    MavMissionResult.INVALID_SEQUENCE: "an item out of sequence",
    MavMissionResult.DENIED: "denied: the vehicle does not accept mission changes now",
    MavMissionResult.OPERATION_CANCELLED: "the operation was cancelled",
}


def result_name(code: int) -> str:
    """``MAV_MISSION_NO_SPACE`` style name of a MAV_MISSION_RESULT code."""
    try:
        return f"MAV_MISSION_{MavMissionResult(code).name}"
    except ValueError:
        return f"MAV_MISSION_RESULT {code}"


def describe_result(code: int) -> str:
    """``MAV_MISSION_NO_SPACE (more items than the vehicle can store)``."""
    try:
        words = _RESULT_WORDS[MavMissionResult(code)]
    except ValueError:
        words = "a result code this version of uavgso does not know"
    return f"{result_name(code)} ({words})"


def parse_result(text: str) -> MavMissionResult:
    """A MAV_MISSION_RESULT from ``NO_SPACE``, ``MAV_MISSION_NO_SPACE``, ``no-space`` or ``4``."""
    key = text.strip().upper().replace("-", "_")
    if key.startswith("MAV_MISSION_"):
        key = key[len("MAV_MISSION_"):]
    if key.isdigit():
        return MavMissionResult(int(key))
    return MavMissionResult[key]


def type_name(mission_type: int) -> str:
    """``mission``, ``fence`` or ``rally``."""
    try:
        return MissionType(mission_type).name.lower()
    except ValueError:
        return f"mission type {mission_type}"


def item_int_fields(item: MissionItem, target_system: int, target_component: int,
                    mission_type: int) -> dict[str, Any]:
    """Keyword arguments of ``mission_item_int_encode`` for ``item`` (its mission_type forced)."""
    return dict(target_system=target_system, target_component=target_component, seq=item.seq,
                frame=int(item.frame), command=int(item.command), current=int(item.current),
                autocontinue=int(item.autocontinue), param1=float(item.param1), param2=float(item.param2),
                param3=float(item.param3), param4=float(item.param4), x=int(item.x), y=int(item.y),
                z=float(item.z), mission_type=int(mission_type))


def _xy_to_int(frame: int, value: float) -> int:
    if not math.isfinite(value):
        return 0
    if frame in GLOBAL_FRAMES:
        return round(value * 1e7)
    if frame in LOCAL_FRAMES:
        return round(value * 1e4)
    return round(value)


def item_from_message(msg: Any) -> MissionItem:
    """A MissionItem from MISSION_ITEM_INT, or from legacy MISSION_ITEM (float x/y converted)."""
    frame = int(msg.frame)
    if msg.get_type() == "MISSION_ITEM":
        x, y = _xy_to_int(frame, float(msg.x)), _xy_to_int(frame, float(msg.y))
    else:
        x, y = int(msg.x), int(msg.y)
    return MissionItem(seq=int(msg.seq), frame=frame, command=int(msg.command), param1=float(msg.param1),
                       param2=float(msg.param2), param3=float(msg.param3), param4=float(msg.param4), x=x, y=y,
                       z=float(msg.z), current=int(msg.current), autocontinue=int(msg.autocontinue),
                       mission_type=int(getattr(msg, "mission_type", 0)))
