"""``QGC WPL 110`` text missions (``.waypoints``: MAVProxy, Mission Planner, ``pymavlink.mavwp``).

Format: the line ``QGC WPL 110``, then one line per item with 12 tab-separated fields
``seq current frame command p1 p2 p3 p4 lat lon alt autocontinue``, lat/lon in plain degrees; lines
starting with ``#`` are comments (pymavlink's loader skips them). Frames are written with the non-INT ids
(3 relative, 0 AMSL, 2 mission), because the file's consumers turn each line into a float MISSION_ITEM;
lat/lon get 8 decimals (exact for degE7), other numbers the shortest text that reads back to the same
float, NaN as ``nan`` (as pymavlink's own writer does). The file holds the mission only.

**Home.** The tools disagree on line 0, so each autopilot's file is written as the tools that use it
read it back:

* MAVProxy's ``wp load`` uploads every line as it is, line 0 included; ``wp save`` writes what the
  vehicle returns. ArduPilot's seq 0 is its home (it replaces whatever is uploaded there), so an
  ArduPilot file has a home line; PX4 flies seq 0, so a PX4 file saved by MAVProxy has none.
* QGroundControl reads line 0 of every WPL 110 file as the planned home and drops it (whatever its
  command), and Mission Planner writes a home line (NAV_WAYPOINT, frame 0, AMSL altitude).

So an ArduPilot file starts with the home line; a PX4 file starts with its first mission item, as MAVProxy
saves it, so that ``wp load`` uploads exactly the mission, and carries the planned home in a comment
before it (``# planned home (not a mission item): LAT LON ALT``), which QGroundControl refuses as a
corrupt line rather than dropping the takeoff as home.

Reading: a home comment means every line is an item; otherwise line 0 is the home line when it is one
(NAV_WAYPOINT, or 0 as Mission Planner writes it, in frame 0: MAVProxy saves a PX4 waypoint in frame 5 or
6, never 0), and then it is home for either autopilot (kept as ArduPilot's seq 0, dropped for PX4: how
uavgso and Mission Planner wrote PX4 files before). A line 0 that is no home line is a PX4 file as
MAVProxy saves it: read for PX4 every line is an item and there is no planned home; read for ArduPilot
it is refused, since ArduPilot would overwrite that item with its home. Asked for no autopilot, the
reader takes the file's own: ArduPilot when line 0 is a home line, else PX4.

``pymavlink.mavwp`` is not used: its writer prints every number with ``%f`` (6 decimals: lat/lon lose the
7th degE7 digit, and ArduPilot's centimetre-exact float32 altitudes such as 0.53000003 become 0.530000,
which ArduPilot stores as 52 cm), and its loader opens the path itself (no guard against a FIFO), builds
float MISSION_ITEMs and checks nothing but the field count. The tests use it as an independent reader.
"""

from __future__ import annotations

import math
import re
from dataclasses import replace
from pathlib import Path

from ..autopilot.profiles import ARDUPILOT, profile_for, renumber
from ..errors import MissionFileError, UsageError
from ..files import read_text_file, write_text_file
from .items import GeoPoint, MavCmd, MavFrame, MissionItem, MissionPlan
from .planfile import file_frame, file_xy, has_position, int_frame, known_command
from .validate import UINT16_MAX, command_name, home_problem, item_problem, validate_plan

HEADER = "QGC WPL 110"
HOME_COMMENT = "# planned home (not a mission item):"
_HOME_COMMENT = re.compile(r"#\s*planned home[^:]*:\s*(\S+)\s+(\S+)\s+(\S+)\s*$")
_INT_FIELDS = {0: "seq", 1: "current", 2: "frame", 3: "command", 11: "autocontinue"}
_FLOAT_FIELDS = {4: "param1", 5: "param2", 6: "param3", 7: "param4", 8: "latitude", 9: "longitude", 10: "altitude"}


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


def _is_home_line(item: MissionItem, frame_in_file: int) -> bool:
    return item.seq == 0 and item.command == MavCmd.NAV_WAYPOINT and frame_in_file == MavFrame.GLOBAL


def plan_to_wpl(plan: MissionPlan) -> str:
    """The plan's mission as WPL 110 text (the fence and rally lists are not included): for ArduPilot home
    on line 0; for PX4 the items from line 0, with the planned home in a comment before them."""
    profile = profile_for(plan.autopilot)
    flown = profile.without_home_item(plan.mission)
    if profile.home_item_at_seq0:
        if plan.home is None:
            raise UsageError("an ArduPilot .waypoints file starts with the home position, and this plan has none")
        return "\n".join([HEADER, *(_line(item) for item in ARDUPILOT.with_home_item(flown, plan.home))]) + "\n"
    lines = [HEADER]
    if plan.home is not None:
        lines.append(f"{HOME_COMMENT} {plan.home.lat_deg!r} {plan.home.lon_deg!r} {plan.home.alt_m!r}")
    elif flown and _is_home_line(flown[0], file_frame(flown[0].frame)):
        raise UsageError("this PX4 mission starts with a NAV_WAYPOINT in frame 0, which a .waypoints reader "
                         "takes for the home line; write a .plan instead")
    return "\n".join([*lines, *(_line(item) for item in flown)]) + "\n"


def write_wpl(plan: MissionPlan, path: str | Path) -> Path:
    """Write the plan's mission as a ``.waypoints`` file; returns the path."""
    return write_text_file(path, plan_to_wpl(plan), "waypoints file")


def _fields(fields: list[str], where: str) -> tuple[list[int], list[float]]:
    ints, floats = [], []
    for index, name in _INT_FIELDS.items():
        try:
            ints.append(int(fields[index]))
        except ValueError:
            raise MissionFileError(f"{where}: field {index + 1} ({name}) {fields[index][:20]!r} is not an integer") from None
    for index, name in _FLOAT_FIELDS.items():
        try:
            floats.append(float(fields[index]))
        except ValueError:
            raise MissionFileError(f"{where}: field {index + 1} ({name}) {fields[index][:20]!r} is not a number") from None
    return ints, floats


def _parse_line(fields: list[str], where: str) -> tuple[MissionItem, int]:
    """One line as a MissionItem (INT frame ids, degE7 x/y) and the frame id as the file wrote it."""
    (seq, current, frame_in_file, command, autocontinue), (p1, p2, p3, p4, lat, lon, alt) = _fields(fields, where)
    if not 0 <= seq <= UINT16_MAX:
        raise MissionFileError(f"{where}: seq {seq} is outside uint16")
    try:
        frame = int_frame(frame_in_file)
    except ValueError as exc:
        raise MissionFileError(f"{where}: frame: {exc}") from None
    try:
        x, y = file_xy(frame, lat, lon)
    except ValueError as exc:
        raise MissionFileError(f"{where}: {exc}") from None
    item = MissionItem(seq=seq, frame=frame, command=known_command(command), param1=p1, param2=p2, param3=p3,
                       param4=p4, x=x, y=y, z=alt, current=current, autocontinue=autocontinue)
    return item, frame_in_file


def _home_comment(line: str, where: str) -> GeoPoint | None:
    match = _HOME_COMMENT.match(line)
    if match is None:
        return None
    try:
        home = GeoPoint(*(float(v) for v in match.groups()))
    except ValueError:
        raise MissionFileError(f"{where}: the planned home comment needs three numbers (lat lon alt)") from None
    problem = home_problem(home)
    if problem:
        raise MissionFileError(f"{where}: planned home: {problem}")
    return home


def _read_lines(text: str, source: str) -> tuple[GeoPoint | None, list[tuple[MissionItem, int, str]]]:
    """The planned-home comment (if any, before the first item) and each item line as (item, frame id as
    written, where)."""
    lines = text.splitlines()
    if not lines or lines[0].strip() != HEADER:
        raise MissionFileError(f"{source}: first line must be {HEADER!r}")
    home: GeoPoint | None = None
    parsed: list[tuple[MissionItem, int, str]] = []
    for number, raw in enumerate(lines[1:], start=2):
        line = raw.strip()
        where = f"{source}:{number}"
        if line.startswith("#"):
            if not parsed and home is None:
                home = _home_comment(line, where)
            continue
        if not line:
            continue
        fields = line.split()
        if len(fields) != 12:
            raise MissionFileError(f"{where}: expected 12 fields, got {len(fields)}")
        item, frame_in_file = _parse_line(fields, where)
        if item.seq == 0 and item.command == 0 and frame_in_file == MavFrame.GLOBAL:
            item = replace(item, command=MavCmd.NAV_WAYPOINT)  # Mission Planner's home line (as pymavlink reads it)
        if item.seq != len(parsed):
            raise MissionFileError(f"{where}: seq {item.seq} out of order (expected {len(parsed)})")
        parsed.append((item, frame_in_file, where))
    if not parsed:
        raise MissionFileError(f"{source}: no home line (line 0) and no items")
    return home, parsed


def wpl_to_plan(text: str, *, autopilot: str | None = None, source: str = "<waypoints>") -> MissionPlan:
    """Parse WPL 110 text for ``autopilot`` (the module docstring says which line is home for which).
    None: the file's own layout decides, ArduPilot when line 0 is a home line, else PX4. The items are put
    in the autopilot's native form (``AutopilotProfile.native``), as the compiler makes them, and validated.

    ``current`` is normalised to 1 on the first flown item only (files differ on where they put it).
    """
    home, parsed = _read_lines(text, source)
    first, first_frame, _ = parsed[0]
    home_line = home is None and _is_home_line(first, first_frame)
    profile = profile_for(autopilot or ("ardupilot" if home_line else "px4"))
    for item, _, where in parsed:
        problem = item_problem(item, item.mission_type, profile)
        if problem:
            raise MissionFileError(f"{where}: {problem}")
    flown = [item for item, _, _ in parsed]
    if home_line:
        home, flown = GeoPoint(first.x / 1e7, first.y / 1e7, first.z), flown[1:]
        problem = home_problem(home)
        if problem:
            raise MissionFileError(f"{source}: line 0 (home): {problem}")
    elif home is None and profile.home_item_at_seq0:
        raise MissionFileError(
            f"{source}: line 0 is {command_name(first.command)} in frame {first_frame}, not a home line "
            f"(NAV_WAYPOINT in frame 0), and {profile.name} replaces seq 0 with its home: this item would be "
            "lost. A PX4 mission as MAVProxy saves it? It is for PX4 (--autopilot px4); or put a home line first")
    flown = [replace(item, current=1 if i == 0 else 0) for i, item in enumerate(flown)]
    listed = profile.with_home_item(flown, home) if home is not None else renumber(flown)  # no home: PX4 only
    mission = tuple(profile.native(item) for item in listed)
    return validate_plan(MissionPlan(mission=mission, home=home, autopilot=profile.name), source)


def read_wpl(path: str | Path, *, autopilot: str | None = None) -> MissionPlan:
    """Read a ``.waypoints`` file (see :func:`wpl_to_plan`)."""
    return wpl_to_plan(read_text_file(path, "waypoints file"), autopilot=autopilot, source=str(path))
