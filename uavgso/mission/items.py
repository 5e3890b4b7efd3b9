"""Mission items as plain data, mirroring MAVLink's MISSION_ITEM_INT; the enums they are made of come from
:mod:`uavgso.autopilot.mavlink` (and are importable from here, where the items are)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ..autopilot.mavlink import MavCmd, MavFrame, MavMissionResult, MissionType

__all__ = ["GeoPoint", "MavCmd", "MavFrame", "MavMissionResult", "MissionItem", "MissionPlan", "MissionType"]


@dataclass(frozen=True, slots=True)
class MissionItem:
    """One MISSION_ITEM_INT: x/y are degE7 integers for global frames, z is metres (or param7)."""

    seq: int
    frame: int
    command: int
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = math.nan
    x: int = 0
    y: int = 0
    z: float = 0.0
    current: int = 0
    autocontinue: int = 1
    mission_type: int = MissionType.MISSION


@dataclass(frozen=True, slots=True)
class GeoPoint:
    lat_deg: float
    lon_deg: float
    alt_m: float


@dataclass(frozen=True, slots=True)
class MissionPlan:
    """Everything that goes to a vehicle: mission, fence and rally lists, and the planned home."""

    mission: tuple[MissionItem, ...]
    fence: tuple[MissionItem, ...] = ()
    rally: tuple[MissionItem, ...] = ()
    home: GeoPoint | None = None
    autopilot: str = "px4"
    metadata: dict[str, object] = field(default_factory=dict)
