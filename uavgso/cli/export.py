"""``uavgso export``: plan and compile a mission and write it as a QGC ``.plan`` or ``.waypoints`` file.

A dry run: nothing is sent to a vehicle. The output file's extension picks the format.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..autopilot.profiles import PROFILES, profile_for
from ..errors import UsageError
from ..mission.items import MissionPlan
from ..mission.planfile import write_plan
from ..mission.source import load_mission_plan
from ..mission.validate import NOTHING_TO_WRITE, require_mission_items
from ..mission.wpl import write_wpl
from .plan import add_planner_options, planner_overrides

WRITERS = {".plan": write_plan, ".waypoints": write_wpl}

EPILOG = """\
examples:
  uavgso export missions/map1.yaml -o map1.plan
  uavgso export missions/map2.yaml -o map2.waypoints --autopilot ardupilot --seed 3
  uavgso export map1.plan -o map1.waypoints

The .plan file opens in QGroundControl (mission, geofence); .waypoints (QGC WPL 110) in MAVProxy or
Mission Planner and holds the mission only: home on line 0 for ArduPilot; for PX4 the mission from line 0,
as MAVProxy saves it (the planned home in a comment). The geofence is the map's bounds as an inclusion
polygon and, for a site, its no-fly zones as exclusion polygons and circles. The fence ceiling is not a
fence item: set GF_MAX_VER_DIST (PX4) or FENCE_ALT_MAX (ArduPilot) to the altitude printed in the summary
(docs/frames-and-altitudes.md). Nothing is
written unless every item is one a vehicle can hold (exit 2 names the item and field).
"""


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``export`` sub-command."""
    parser = subparsers.add_parser(
        "export", help="write the compiled mission to a .plan or .waypoints file (dry run, no link)",
        description="Plan and compile a mission (or convert a finished one) and write it to a file. "
                    "A dry run: nothing is sent to a vehicle; the output extension picks the format.",
        epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("mission", metavar="MISSION", type=Path,
                        help="mission YAML (planned and compiled now), or a .plan/.waypoints file to convert")
    parser.add_argument("-o", "--output", metavar="FILE", type=Path, required=True,
                        help="output file: FILE.plan (QGroundControl) or FILE.waypoints (QGC WPL 110)")
    parser.add_argument("--autopilot", choices=sorted(PROFILES),
                        help="target autopilot (default: the mission file's mission.autopilot)")
    add_planner_options(parser)
    parser.set_defaults(func=run)


def summary(plan: MissionPlan, path: Path) -> str:
    """One line: how many items went where, and the fence ceiling parameter to set."""
    flown = len(profile_for(plan.autopilot).without_home_item(plan.mission))
    text = f"{plan.autopilot}: {flown} mission items"
    if plan.autopilot == "ardupilot":
        text += " (+ home item at seq 0)"
    if path.suffix.lower() == ".waypoints":
        if plan.autopilot == "ardupilot":
            text += ", home on line 0"
        else:
            text += ", no home line" + (" (planned home in a comment)" if plan.home is not None else "")
        if plan.fence:
            text += f", fence not written ({len(plan.fence)} vertices need a .plan file)"
    else:
        text += f", {len(plan.fence)} fence vertices"
    ceiling = plan.metadata.get("fence_alt_max_m")
    if ceiling is not None and plan.fence:
        text += f", fence ceiling {ceiling} m ({plan.metadata.get('fence_alt_max_param', 'parameter')})"
    return f"{text} -> {path}"


def run(args: argparse.Namespace) -> int:
    """Export ``args.mission`` to ``args.output``; returns the exit code."""
    writer = WRITERS.get(args.output.suffix.lower())
    if writer is None:
        raise UsageError(f"{args.output}: output must end in .plan or .waypoints")
    plan = load_mission_plan(args.mission, autopilot=args.autopilot, planner=args.planner, seed=args.seed,
                             **planner_overrides(args))
    if not (writer is write_plan and plan.fence):
        require_mission_items(plan, str(args.mission), NOTHING_TO_WRITE)
    writer(plan, args.output)
    print(f"uavgso: wrote {summary(plan, args.output)}", file=sys.stderr)
    return 0
