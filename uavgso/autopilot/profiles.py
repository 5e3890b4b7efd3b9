"""What differs between PX4 and ArduPilot when a mission is compiled, stored or compared.

**Seq 0.** PX4 flies it; ArduPilot reserves it for the home position (it overwrites whatever is
uploaded there and returns the current home on download). An ArduPilot mission therefore carries a
home item at seq 0 (NAV_WAYPOINT, frame GLOBAL, home lat/lon, AMSL altitude) that
:meth:`AutopilotProfile.with_home_item` inserts for upload and :meth:`AutopilotProfile.without_home_item`
strips before comparing or writing a QGC ``.plan`` (where ``plannedHomePosition`` plays that role).

**Storage.** Neither autopilot stores a MISSION_ITEM_INT as it came. :attr:`AutopilotProfile.stored`
says what a download returns for an uploaded item, as measured on PX4 main (July 2025, SIH) and
ArduCopter 4.8-dev SITL and read in ArduPilot's ``AP_Mission`` (``mavlink_int_to_mission_cmd`` /
``mission_cmd_to_mavlink_int``), ``AC_PolyFence_loader`` and ``AP_Rally``:

* both: float fields travel as float32; fence items come back with autocontinue 0 and param2..4 0
  (a return point's param1 too), rally points with param1..4 0;
* PX4: global frames come back as their ``_INT`` ids (0/3/10 -> 5/6/11), fence items as GLOBAL_INT;
  lat/lon and altitudes come back as sent (float32), NaN as NaN;
* ArduPilot (Copter): frames come back as their plain ids (5/6/11 -> 0/3/10); the altitude is kept in
  whole centimetres, as ``float32(z) * 100`` truncated toward zero (0.53 m is stored as 52 cm, since
  float32(0.53) = 0.52999997); items without a location (RTL, DO_CHANGE_SPEED) come back in frame 0
  with x/y/z 0; mission items with autocontinue 1; each command keeps only some params (table
  ``_ARDUPILOT_PARAMS``: NAV_WAYPOINT keeps its hold time in whole seconds and drops the acceptance
  radius, which ArduCopter takes from ``WPNAV_RADIUS``; a NaN yaw reads back 0, NAV_LAND's as 1);
  fence items come back in frame 0 with z 0; rally points in frame 3 (or 0), autocontinue 0, z in whole
  metres (truncated).

What the tables leave out (PX4's mission params, commands uavgso does not emit) is compared as sent,
after the frame mapping: a difference there is reported, not assumed away.

:attr:`AutopilotProfile.native` is the form uavgso gives items for an autopilot (the compiler and the
file readers use it): the frame ids that autopilot stores, and for ArduPilot the altitude on its
centimetre grid (sent so that it is stored as the nearest centimetre, not truncated) and NaN yaw as 0,
which it accepts and stores anyway. It never drops a param the user set.

Altitude limits of a geofence are not fence items on either autopilot but parameters:
``GF_MAX_VER_DIST`` on PX4 and ``FENCE_ALT_MAX`` on ArduPilot (both metres above home).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np

from ..errors import UsageError
from ..mission.items import GeoPoint, MavCmd, MavFrame, MissionItem, MissionType
from .mavlink import MAV_AUTOPILOT_ARDUPILOTMEGA, MAV_AUTOPILOT_PX4

ItemForm = Callable[[MissionItem], MissionItem]


@dataclass(frozen=True, slots=True)
class AutopilotProfile:
    """Static facts about one autopilot family that the compiler, the file readers and verification need.

    The item limits are conservative defaults, used to refuse a list that cannot fit before anything is
    sent. PX4 NuttX builds store 500 mission items (``NUM_MISSIONS_SUPPORTED``; SITL far more) and up to
    128 fence points in dataman (16 on memory-constrained boards); ArduPilot's limits depend on the
    board's storage. The vehicle's own answer (MAV_MISSION_NO_SPACE) remains the final word.
    ``stored`` and ``native`` map an item to its stored and its native form (module docstring);
    ``acceptance_radius_param`` names the parameter that sets the waypoint acceptance radius when the
    autopilot does not keep NAV_WAYPOINT's param2 (None: it does). ``clears_all_types``: MISSION_CLEAR_ALL
    with MAV_MISSION_TYPE_ALL clears all lists (PX4); ArduPilot answers it with MAV_MISSION_UNSUPPORTED.
    ``nan_params``: the (command, param index 1..4) pairs the autopilot accepts as NaN in mission items
    (None: wherever MAVLink allows NaN); ``max_alt_m``: the largest altitude it stores (None: float32 is the limit).
    """

    name: str
    mav_autopilot: int
    home_item_at_seq0: bool
    max_mission_items: int
    max_fence_items: int
    fence_alt_max_param: str
    stored: ItemForm
    native: ItemForm
    acceptance_radius_param: str | None = None
    clears_all_types: bool = True
    nan_params: frozenset[tuple[int, int]] | None = None
    max_alt_m: float | None = None

    def home_item(self, home: GeoPoint) -> MissionItem:
        """The seq-0 placeholder ArduPilot expects: NAV_WAYPOINT at home, frame GLOBAL, z = AMSL."""
        return MissionItem(seq=0, frame=MavFrame.GLOBAL, command=MavCmd.NAV_WAYPOINT,
                           param1=0.0, param2=0.0, param3=0.0, param4=0.0,
                           x=round(home.lat_deg * 1e7), y=round(home.lon_deg * 1e7), z=float(home.alt_m),
                           current=0, autocontinue=1)

    def with_home_item(self, items: Sequence[MissionItem], home: GeoPoint) -> tuple[MissionItem, ...]:
        """The items as uploaded: for ArduPilot a home item at seq 0 and the rest shifted by one."""
        if not self.home_item_at_seq0:
            return renumber(items)
        return renumber([self.home_item(home), *items])

    def without_home_item(self, items: Sequence[MissionItem]) -> tuple[MissionItem, ...]:
        """The flown items only (ArduPilot's seq 0 dropped), renumbered from 0."""
        if not self.home_item_at_seq0 or not items:
            return tuple(items)
        return renumber(items[1:])


def renumber(items: Sequence[MissionItem]) -> tuple[MissionItem, ...]:
    """The same items with seq = position in the list."""
    return tuple(item if item.seq == i else replace(item, seq=i) for i, item in enumerate(items))


# ------------------------------------------------------------------------------------------- storage

_TO_INT_FRAME = {MavFrame.GLOBAL: MavFrame.GLOBAL_INT, MavFrame.GLOBAL_RELATIVE_ALT: MavFrame.GLOBAL_RELATIVE_ALT_INT,
                 MavFrame.GLOBAL_TERRAIN_ALT: MavFrame.GLOBAL_TERRAIN_ALT_INT}
_TO_PLAIN_FRAME = {v: k for k, v in _TO_INT_FRAME.items()}
_FENCE_COMMANDS = frozenset({MavCmd.NAV_FENCE_RETURN_POINT, MavCmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                             MavCmd.NAV_FENCE_POLYGON_VERTEX_EXCLUSION, MavCmd.NAV_FENCE_CIRCLE_INCLUSION,
                             MavCmd.NAV_FENCE_CIRCLE_EXCLUSION})
# Fence and rally params both autopilots keep: the polygon's vertex count and the circle's radius.
_FENCE_PARAM1 = frozenset(_FENCE_COMMANDS - {MavCmd.NAV_FENCE_RETURN_POINT})

# How ArduCopter keeps param1..param4 of the mission commands it stores (one letter each):
# "f" float32, "i" whole number (truncated toward zero), "0" not kept (reads back 0),
# "s" sign only (-1 if negative, else 1; NaN gives 1), "b" flag (1 if positive, else 0).
_ARDUPILOT_PARAMS: dict[int, str] = {
    MavCmd.NAV_WAYPOINT: "i000",       # hold time s; acceptance radius, pass radius, yaw not kept
    MavCmd.NAV_TAKEOFF: "i000",        # (plane) minimum pitch
    MavCmd.NAV_LAND: "i00s",           # (plane) abort altitude; yaw kept as a direction flag
    MavCmd.NAV_LOITER_UNLIM: "00i0",   # radius m, sign = direction
    MavCmd.NAV_LOITER_TIME: "i0sb",    # time s; direction; crosstrack exit flag
    MavCmd.NAV_RETURN_TO_LAUNCH: "0000",
    MavCmd.DO_CHANGE_SPEED: "iff0",    # speed type; speed m/s; throttle %
}
_ARDUPILOT_LOCATED = frozenset(_ARDUPILOT_PARAMS) - {MavCmd.NAV_RETURN_TO_LAUNCH, MavCmd.DO_CHANGE_SPEED}
# ArduPilot accepts NaN only in param4 of these (NaN elsewhere is refused with INVALID_PARAMn).
_ARDUPILOT_NAN_YAW = frozenset({MavCmd.NAV_WAYPOINT, MavCmd.NAV_TAKEOFF, MavCmd.NAV_LAND, MavCmd.NAV_LOITER_UNLIM})
#: ArduPilot keeps an altitude as int32 centimetres (``Location::alt``).
ARDUPILOT_MAX_ALT_M = (2**31 - 1) / 100


def _f32(value: float) -> float:
    return float(np.float32(value))


def _kept(kind: str, value: float) -> float:
    if kind == "f":
        return _f32(value)
    if kind == "s":
        return -1.0 if value < 0 else 1.0
    if kind == "b":
        return 1.0 if value > 0 else 0.0
    if kind == "i" and math.isfinite(value):
        return float(math.trunc(value))
    return 0.0


def _params(item: MissionItem, kinds: str) -> dict[str, float]:
    values = (item.param1, item.param2, item.param3, item.param4)
    return {f"param{i + 1}": _kept(kind, v) for i, (kind, v) in enumerate(zip(kinds, values))}


def _fence_or_rally(item: MissionItem, frame: int, z: float, autocontinue: int = 0) -> MissionItem:
    """A fence or rally item as both autopilots keep it (of the params only fence param1 survives)."""
    param1 = _f32(item.param1) if item.command in _FENCE_PARAM1 else 0.0
    return replace(item, frame=frame, param1=param1, param2=0.0, param3=0.0, param4=0.0, z=z,
                   autocontinue=autocontinue)


def _px4_stored(item: MissionItem) -> MissionItem:
    if item.mission_type == MissionType.FENCE and item.command in _FENCE_COMMANDS:
        return _fence_or_rally(item, MavFrame.GLOBAL_INT, item.z)
    frame = _TO_INT_FRAME.get(item.frame, item.frame)
    if item.mission_type == MissionType.RALLY and item.command == MavCmd.NAV_RALLY_POINT:
        return _fence_or_rally(item, frame, item.z, item.autocontinue)
    return replace(item, frame=frame)


def ardupilot_alt_cm(z: float) -> int:
    """The altitude ArduPilot stores for ``z``: float32(z) * 100 in float32, truncated to whole centimetres."""
    return int(np.float32(z) * np.float32(100.0))


def ardupilot_alt_from_cm(cm: int) -> float:
    """The z ArduPilot sends back for ``cm`` centimetres (cm / 100 in float32)."""
    return float(np.float32(cm) / np.float32(100.0))


def ardupilot_wire_alt(z: float) -> float:
    """The float32 value nearest to ``z`` rounded to the centimetre that ArduPilot stores as exactly that
    centimetre (float32(0.53) would be stored as 52 cm; the next float32 up is stored as 53). An altitude
    ArduPilot cannot store is returned as it is (validation refuses it)."""
    if not math.isfinite(z) or abs(z) > ARDUPILOT_MAX_ALT_M:
        return z
    cm = round(z * 100)
    wire = np.float32(cm / 100)
    towards = np.float32(math.inf if cm >= 0 else -math.inf)
    while ardupilot_alt_cm(float(wire)) != cm:
        wire = np.nextafter(wire, towards)
    return float(wire)


def _ardupilot_stored(item: MissionItem) -> MissionItem:
    plain = _TO_PLAIN_FRAME.get(item.frame, item.frame)
    if item.mission_type == MissionType.FENCE and item.command in _FENCE_COMMANDS:
        return _fence_or_rally(item, MavFrame.GLOBAL, 0.0)
    if item.mission_type == MissionType.RALLY and item.command == MavCmd.NAV_RALLY_POINT:
        return _fence_or_rally(item, plain, float(math.trunc(_f32(item.z))) if math.isfinite(item.z) else item.z)
    kinds = _ARDUPILOT_PARAMS.get(item.command)
    if item.mission_type != MissionType.MISSION or kinds is None:
        return replace(item, frame=plain)
    kept = _params(item, kinds)
    if item.command not in _ARDUPILOT_LOCATED:
        return replace(item, frame=MavFrame.GLOBAL, x=0, y=0, z=0.0, autocontinue=1, **kept)
    z = ardupilot_alt_from_cm(ardupilot_alt_cm(item.z)) if math.isfinite(item.z) else item.z
    return replace(item, frame=plain, z=z, autocontinue=1, **kept)


def _px4_native(item: MissionItem) -> MissionItem:
    return replace(item, frame=_TO_INT_FRAME.get(item.frame, item.frame))


def _ardupilot_native(item: MissionItem) -> MissionItem:
    if item.mission_type == MissionType.FENCE and item.command in _FENCE_COMMANDS:
        return replace(item, frame=MavFrame.GLOBAL)
    item = replace(item, frame=_TO_PLAIN_FRAME.get(item.frame, item.frame))
    if item.mission_type != MissionType.MISSION or item.command not in _ARDUPILOT_LOCATED:
        return item
    param4 = 0.0 if item.command in _ARDUPILOT_NAN_YAW and math.isnan(item.param4) else item.param4
    return replace(item, z=ardupilot_wire_alt(item.z), param4=param4)


PX4 = AutopilotProfile(name="px4", mav_autopilot=MAV_AUTOPILOT_PX4, home_item_at_seq0=False,
                       max_mission_items=500, max_fence_items=64, fence_alt_max_param="GF_MAX_VER_DIST",
                       stored=_px4_stored, native=_px4_native)
ARDUPILOT = AutopilotProfile(name="ardupilot", mav_autopilot=MAV_AUTOPILOT_ARDUPILOTMEGA, home_item_at_seq0=True,
                             max_mission_items=700, max_fence_items=70, fence_alt_max_param="FENCE_ALT_MAX",
                             stored=_ardupilot_stored, native=_ardupilot_native,
                             acceptance_radius_param="WPNAV_RADIUS", clears_all_types=False,
                             nan_params=frozenset((command, 4) for command in _ARDUPILOT_NAN_YAW),
                             max_alt_m=ARDUPILOT_MAX_ALT_M)

PROFILES: dict[str, AutopilotProfile] = {p.name: p for p in (PX4, ARDUPILOT)}


def profile_for(name: str) -> AutopilotProfile:
    """The profile called ``name`` ("px4" or "ardupilot", case-insensitive)."""
    try:
        return PROFILES[name.strip().lower()]
    except (KeyError, AttributeError):
        raise UsageError(f"unknown autopilot {name!r} (expected one of: {', '.join(PROFILES)})") from None


def profile_for_autopilot_id(mav_autopilot: int) -> AutopilotProfile:
    """The profile for a HEARTBEAT.autopilot / .plan firmwareType value (12 PX4, 3 ArduPilot)."""
    for profile in PROFILES.values():
        if profile.mav_autopilot == mav_autopilot:
            return profile
    raise UsageError(f"unsupported MAV_AUTOPILOT {mav_autopilot} (supported: 12 = PX4, 3 = ArduPilot)")
