"""``QGC WPL 110`` text missions (``.waypoints``: MAVProxy, Mission Planner, ``pymavlink.mavwp``).

Format: the line ``QGC WPL 110``, then one line per item with 12 tab-separated fields
``seq current frame command p1 p2 p3 p4 lat lon alt autocontinue``, lat/lon in plain degrees. Line 0 is
home (ArduPilot convention: NAV_WAYPOINT, frame 0, AMSL altitude), for PX4 plans too, and a PX4 reader
drops it again. Frames are written with the non-INT ids (3 relative, 0 AMSL, 2 mission), because the
file's consumers turn each line into a float MISSION_ITEM; lat/lon get 8 decimals (exact for degE7),
other numbers the shortest text that reads back to the same float, NaN as ``nan`` (as pymavlink's own
writer does). The file holds the mission only: no fence, no rally points.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

from ..errors import MissionFileError, UsageError
from .items import GeoPoint, MissionItem, MissionPlan
from .planfile import file_frame, has_position, int_frame, known_command, write_text_file
from .profiles import ARDUPILOT, profile_for

HEADER = "QGC WPL 110"


def _num(value: float) -> str:
    return "nan" if math.isnan(value) else repr(float(value))


def _line(item: MissionItem) -> str:
    frame = file_frame(item.frame)
    if has_position(frame):
        lat, lon = f"{item.x / 1e7:.8f}", f"{item.y / 1e7:.8f}"
    else:
        lat, lon = f"{float(item.x):.8f}", f"{float(item.y):.8f}"
    fields = [str(item.seq), str(int(item.current)), str(frame), str(int(item.command)),
              _num(item.param1), _num(item.param2), _num(item.param3), _num(item.param4),
              lat, lon, _num(item.z), str(int(item.autocontinue))]
    return "\t".join(fields)


def plan_to_wpl(plan: MissionPlan) -> str:
    """The plan's mission as WPL 110 text, home on line 0 (the fence and rally lists are not included)."""
    if plan.home is None:
        raise UsageError("a .waypoints file starts with the home position, and this plan has none")
    flown = profile_for(plan.autopilot).without_home_item(plan.mission)
    items = ARDUPILOT.with_home_item(flown, plan.home)
    return "\n".join([HEADER, *(_line(item) for item in items)]) + "\n"


def write_wpl(plan: MissionPlan, path: str | Path) -> Path:
    """Write the plan's mission as a ``.waypoints`` file; returns the path."""
    return write_text_file(path, plan_to_wpl(plan), "waypoints file")


def _parse_line(fields: list[str], where: str) -> MissionItem:
    try:
        seq, current, frame, command = (int(f) for f in fields[:4])
        p1, p2, p3, p4, lat, lon, alt = (float(f) for f in fields[4:11])
        autocontinue = int(fields[11])
    except ValueError:
        raise MissionFileError(f"{where}: a field is not a number") from None
    try:
        frame = int_frame(frame)
    except ValueError as exc:
        raise MissionFileError(f"{where}: {exc}") from None
    scale = 1e7 if has_position(frame) else 1.0
    if not (math.isfinite(lat) and math.isfinite(lon)):
        raise MissionFileError(f"{where}: latitude/longitude must be finite")
    return MissionItem(seq=seq, frame=frame, command=known_command(command), param1=p1, param2=p2, param3=p3, param4=p4,
                       x=round(lat * scale), y=round(lon * scale), z=alt, current=current,
                       autocontinue=autocontinue)


def wpl_to_plan(text: str, *, autopilot: str = "ardupilot", source: str = "<waypoints>") -> MissionPlan:
    """Parse WPL 110 text: line 0 becomes ``plan.home``; for PX4 it is dropped from the mission. The
    items are put in the autopilot's native form (``AutopilotProfile.native``), as the compiler makes them.

    ``current`` is normalised to 1 on the first flown item only (files differ on where they put it).
    """
    profile = profile_for(autopilot)
    lines = text.splitlines()
    if not lines or lines[0].strip() != HEADER:
        raise MissionFileError(f"{source}: first line must be {HEADER!r}")
    items: list[MissionItem] = []
    for number, raw in enumerate(lines[1:], start=2):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        fields = line.split()
        where = f"{source}:{number}"
        if len(fields) != 12:
            raise MissionFileError(f"{where}: expected 12 fields, got {len(fields)}")
        item = _parse_line(fields, where)
        if item.seq != len(items):
            raise MissionFileError(f"{where}: seq {item.seq} out of order (expected {len(items)})")
        items.append(item)
    if not items:
        raise MissionFileError(f"{source}: no home line (line 0) and no items")
    home_item, flown = items[0], items[1:]
    home = GeoPoint(home_item.x / 1e7, home_item.y / 1e7, home_item.z)
    flown = [replace(item, current=1 if i == 0 else 0) for i, item in enumerate(flown)]
    mission = tuple(profile.native(item) for item in profile.with_home_item(flown, home))
    return MissionPlan(mission=mission, home=home, autopilot=profile.name)


def read_wpl(path: str | Path, *, autopilot: str = "ardupilot") -> MissionPlan:
    """Read a ``.waypoints`` file (see :func:`wpl_to_plan`)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        reason = getattr(exc, "strerror", None) or exc
        raise MissionFileError(f"{path}: cannot read waypoints file ({reason})") from None
    return wpl_to_plan(text, autopilot=autopilot, source=str(path))
