"""``uavgso upload``, ``uavgso download`` and ``uavgso clear``: missions to and from a vehicle over MAVLink.

Progress goes to stderr when it is a terminal; the one-line result goes to stdout. Failures are the
exceptions of :mod:`uavgso.errors` (main maps them to exit codes): 2 usage, 3 no heartbeat, 4 refused
or timed out, 5 the read-back differs from the upload.
"""

from __future__ import annotations

import argparse
import logging
import sys
from typing import TYPE_CHECKING, TextIO

from ..mission.items import GeoPoint, MissionPlan, MissionType
from ..mission.validate import UPLOAD_CLEARS, require_mission_items
from . import argtypes
from .status_line import StatusLine

if TYPE_CHECKING:  # the link modules import pymavlink: only on use
    from ..link.connection import Connection
    from ..link.transfer import PlanUploadReport, RetryPolicy

log = logging.getLogger(__name__)

CONNECTION_HELP = ("where the vehicle is: udpin:HOST:PORT / udp:HOST:PORT (listen), udpout:HOST:PORT (send to), "
                   "tcp:HOST:PORT (connect), tcpin:HOST:PORT, MAVSDK URLs (udpin://, udpout://, tcpout://, "
                   "tcpin://, serial://DEV:BAUD) or a serial device with --baud")
EXAMPLES = """examples:
  uavgso upload out/map1.plan --connection udpin:0.0.0.0:14550          # PX4 SITL (it sends to 14550)
  uavgso upload missions/map1.yaml --connection tcp:127.0.0.1:5760      # ArduPilot SITL
  uavgso upload out/map1.plan --connection /dev/ttyUSB0 --baud 57600 --signing-key ~/.uavgso/key
  uavgso download --connection udpin:0.0.0.0:14550 -o onboard.plan
  uavgso clear --connection tcp:127.0.0.1:5760
"""
_CLEAR_TYPES = {"mission": (MissionType.MISSION,), "fence": (MissionType.FENCE,), "rally": (MissionType.RALLY,),
                "all": (MissionType.MISSION, MissionType.FENCE, MissionType.RALLY)}


class _Progress:
    """``uploading mission 12/40`` rewritten in place on a terminal; silent otherwise."""

    def __init__(self, verb: str, stream: TextIO) -> None:
        self.verb = verb
        self.line = StatusLine(stream)

    def __call__(self, mission_type: MissionType, done: int, total: int) -> None:
        self.line.show(f"{self.verb} {mission_type.name.lower()} {done}/{total}")

    def done(self) -> None:
        self.line.clear()


def _add_link_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--connection", required=True, metavar="CONN", help=CONNECTION_HELP)
    parser.add_argument("--baud", type=argtypes.count, metavar="N", help="serial baud rate (required for a device path)")
    parser.add_argument("--autopilot", choices=("px4", "ardupilot"),
                        help="the autopilot's kind; default: from its HEARTBEAT (needed for generic autopilots)")
    parser.add_argument("--signing-key", metavar="FILE",
                        help="MAVLink 2 signing key file: 32 raw bytes, or a passphrase (hashed with SHA-256)")
    parser.add_argument("--timeout-s", type=argtypes.positive, default=10.0, metavar="S",
                        help="how long to wait for the vehicle's heartbeat (default 10)")
    parser.add_argument("--source-system", type=argtypes.system_id, default=255, metavar="ID",
                        help="our MAVLink system id (default 255, as a GCS)")
    parser.add_argument("--retries", type=argtypes.non_negative_int, default=5, metavar="N",
                        help="resend rounds before a silent vehicle fails a transfer (default 5)")


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the upload, download and clear commands."""
    fmt = argparse.RawDescriptionHelpFormatter
    up = subparsers.add_parser("upload", help="upload a mission (and fence) to a vehicle and verify it",
                               description="Upload the mission, fence and rally points of MISSION (a mission "
                                           "file, a QGC .plan or a .waypoints file) to the vehicle, then read "
                                           "them back and compare (unless --no-verify). The file is read and "
                                           "checked before connecting.", epilog=EXAMPLES, formatter_class=fmt)
    up.add_argument("mission", metavar="MISSION|FILE.plan|FILE.waypoints",
                    help="mission YAML (planned now), QGroundControl .plan or WPL 110 .waypoints file")
    _add_link_options(up)
    up.add_argument("--no-verify", action="store_true", help="do not read the upload back to compare it")
    up.set_defaults(func=run_upload)

    down = subparsers.add_parser("download", help="read the vehicle's mission, fence and rally points",
                                 description="Download mission, fence and rally points into a QGC .plan file.",
                                 epilog=EXAMPLES, formatter_class=fmt)
    _add_link_options(down)
    down.add_argument("-o", "--output", required=True, metavar="FILE.plan", help="where to write the plan")
    down.set_defaults(func=run_download)

    clr = subparsers.add_parser("clear", help="clear the vehicle's mission, fence and rally points",
                                description="Clear lists on the vehicle with MISSION_CLEAR_ALL (ArduPilot "
                                            "refuses while in AUTO).", epilog=EXAMPLES, formatter_class=fmt)
    _add_link_options(clr)
    clr.add_argument("--type", choices=tuple(_CLEAR_TYPES), default="all", help="which list (default all)")
    clr.set_defaults(func=run_clear)


def _policy(args: argparse.Namespace) -> RetryPolicy:
    from ..link.transfer import RetryPolicy

    return RetryPolicy(max_retries=args.retries)


def _connection(args: argparse.Namespace) -> Connection:
    """The (unopened) Connection the options describe; usage errors surface before any I/O."""
    from ..link.address import parse_address
    from ..link.connection import Connection
    from ..link.signing import load_signing_key

    address = parse_address(args.connection, baud=args.baud)
    key = load_signing_key(args.signing_key) if args.signing_key else None
    return Connection(address, source_system=args.source_system, heartbeat_timeout_s=args.timeout_s,
                      autopilot=args.autopilot, signing_key=key)


def run_upload(args: argparse.Namespace) -> int:
    from ..link.transfer import upload_plan
    from ..mission.source import open_mission

    policy = _policy(args)
    conn = _connection(args)
    # Read, check (and plan) the mission before connecting: a bad file is exit 2 at once. Without --autopilot
    # it is checked as for PX4, whose checks are the looser (ArduPilot's own follow once it has answered).
    source = open_mission(args.mission, autopilot=args.autopilot or "px4")
    require_mission_items(source.default, args.mission, UPLOAD_CLEARS)
    uploading, verifying = _Progress("uploading", sys.stderr), _Progress("verifying", sys.stderr)
    with conn:
        plan = source.plan_for(conn.autopilot)
        try:
            report = upload_plan(conn, plan, verify=not args.no_verify, policy=policy, on_progress=uploading,
                                 on_verify_progress=verifying)
        finally:
            uploading.done()
            verifying.done()
    print(f"uploaded {_describe_counts(report, conn.autopilot)} to {conn.autopilot} system {conn.target_system} "
          f"on {conn.address} in {report.elapsed_s:.1f} s ({'verified' if report.verified else 'not verified'})")
    return 0


def _describe_counts(report: PlanUploadReport, autopilot: str) -> str:
    """``6 mission items (+ home at seq 0), 4 fence items``."""
    from ..autopilot.profiles import profile_for

    mission = report.count(MissionType.MISSION)
    parts = [f"{mission} mission items"]
    if mission and profile_for(autopilot).home_item_at_seq0:
        parts = [f"{mission - 1} mission items (+ home at seq 0)"]
    parts.append(f"{report.count(MissionType.FENCE)} fence items")
    if any(r.mission_type == MissionType.RALLY for r in report.uploads):
        parts.append(f"{report.count(MissionType.RALLY)} rally points")
    return ", ".join(parts)


def _planned_home(plan: MissionPlan) -> GeoPoint:
    """A home for the .plan file when the vehicle sent no HOME_POSITION: the first located item."""
    from ..autopilot.mavlink import GLOBAL_FRAMES

    for item in plan.mission:
        if item.frame in GLOBAL_FRAMES and (item.x or item.y):
            log.warning("the vehicle sent no HOME_POSITION; the plan's home is the first waypoint")
            return GeoPoint(item.x / 1e7, item.y / 1e7, 0.0)
    log.warning("the vehicle sent no HOME_POSITION and holds no waypoint; the plan's home is 0, 0")
    return GeoPoint(0.0, 0.0, 0.0)


def run_download(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from ..link.transfer import download_plan
    from ..mission.planfile import write_plan

    policy = _policy(args)
    conn = _connection(args)
    progress = _Progress("downloading", sys.stderr)
    with conn:
        try:
            plan = download_plan(conn, policy=policy, on_progress=progress)
        finally:
            progress.done()
    if plan.home is None:
        plan = replace(plan, home=_planned_home(plan))
    path = write_plan(plan, args.output)
    print(f"downloaded {len(plan.mission)} mission, {len(plan.fence)} fence and {len(plan.rally)} rally items "
          f"from {conn.autopilot} system {conn.target_system} to {path}")
    return 0


def run_clear(args: argparse.Namespace) -> int:
    from ..link.transfer import clear

    policy = _policy(args)
    conn = _connection(args)
    kinds = _CLEAR_TYPES[args.type]
    with conn:
        for kind in kinds:
            clear(conn, kind, policy=policy)
    names = ", ".join(k.name.lower() for k in kinds)
    print(f"cleared {names} on {conn.autopilot} system {conn.target_system} on {conn.address}")
    return 0
