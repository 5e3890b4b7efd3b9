"""``uavgso fly``: fly a planned trajectory offboard (PX4 OFFBOARD / ArduPilot GUIDED), or as an AUTO mission
(``--mode auto``), and report how well.

The plan comes from the mission YAML (planned now, as ``uavgso plan`` would), or from a saved
``uavgso plan --json`` result given with ``--plan-json`` (its waypoints; the trajectory through them is
rebuilt deterministically from the mission's vehicle limits). Progress goes to stderr, the report to
stdout. Exit codes: 0 flown, 2 usage, 3 no heartbeat, 4 link failure, 6 planning failed, 7 the flight
was aborted (link lost, vehicle left offboard, goal not reached: the vehicle was commanded to hold),
130 Ctrl-C (after commanding hold and stopping the stream).

``--mode auto`` compiles the plan into a mission for the autopilot's own navigation, uploads and verifies
it, arms, and follows the mission to its end (:mod:`uavgso.offboard.auto_flight`); both modes watch the
vehicle against the corridor (``--corridor-m``, else the mission's ``flight.corridor_m``, else its
``safety_margin_m``) and hold it, exit 7, when it leaves the corridor or enters an inflated obstacle.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any, TextIO

from ..errors import Terminated, UsageError, interrupted_exit_code
from ..spec import TRAJECTORY_MODES
from . import argtypes
from .link_cmds import CONNECTION_HELP
from .plan import add_planner_options, planner_overrides
from .status_line import StatusLine

if TYPE_CHECKING:
    from ..offboard.backend import OffboardBackend
    from ..offboard.streamer import Progress

log = logging.getLogger(__name__)

EXAMPLES = """examples:
  uavgso fly missions/flight/map1.yaml --connection udpin:127.0.0.1:14550 --arm         # PX4 SITL
  uavgso fly missions/flight/map1.yaml --connection tcp:127.0.0.1:5760 --arm            # ArduPilot SITL
  uavgso fly missions/flight/map1.yaml --connection tcpout://127.0.0.1:5760 --arm --backend mavsdk
  uavgso plan missions/flight/map1.yaml --json > plan.json
  uavgso fly missions/flight/map1.yaml --plan-json plan.json --connection udpout:127.0.0.1:14555 --arm --backend mavsdk
  uavgso fake-autopilot --connection udpin:127.0.0.1:14555 --sim --speedup 5 --at-start missions/flight/map1.yaml &
  uavgso fly missions/flight/map1.yaml --connection udpout:127.0.0.1:14555 --arm --speedup 5
  uavgso fly missions/flight/map1.yaml --mode auto --connection udpin:127.0.0.1:14550             # PX4 SITL, AUTO
  uavgso fly missions/flight/map2.yaml --mode auto --connection tcp:127.0.0.1:5760 --speedup 4     # ArduPilot SPEEDUP=4
"""


class FlightProgress:
    """``offboard trajectory 6.3/15.4 s, 12.4 m to go, error 0.04 m`` on stderr: rewritten in place on a
    terminal (5 times a second), one line per second otherwise."""

    def __init__(self, stream: TextIO, *, quiet: bool = False) -> None:
        self.line = StatusLine(stream, plain=True)
        self.quiet = quiet
        self._last = 0.0

    def __call__(self, p: "Progress") -> None:
        now = time.monotonic()
        if self.quiet or now - self._last < (0.2 if self.line.tty else 1.0):
            return
        self._last = now
        error = f"{p.error_m:.2f} m" if p.error_m is not None else "-"
        self.line.show(f"offboard {p.phase} {p.elapsed_s:.1f}/{p.total_s:.1f} s, {p.to_go_m:.1f} m to go, "
                       f"tracking error {error}")

    def done(self) -> None:
        self.line.clear()


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the fly command."""
    p = subparsers.add_parser("fly", help="fly a plan offboard or as an AUTO mission and report how well",
                              description="Plan MISSION (or load --plan-json) and fly it: offboard (default), "
                                          "streaming its trajectory as local NED position+velocity+acceleration "
                                          "setpoints (PX4 OFFBOARD, ArduPilot GUIDED) within the vehicle's own "
                                          "limits; or with --mode auto as a mission the autopilot flies itself "
                                          "(PX4 Mission, ArduPilot AUTO). Either way every position is watched "
                                          "against the corridor around the planned path (hold and exit 7 on "
                                          "leaving it), and the report gives tracking or deviation and clearance.",
                              epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("mission", help="mission YAML file (the world, home and vehicle limits)")
    p.add_argument("--mode", choices=("offboard", "auto"), default="offboard",
                   help="offboard: stream the trajectory as setpoints (default); auto: upload it as a mission, "
                        "arm and fly it in AUTO (PX4 Mission, ArduPilot AUTO) from the ground")
    p.add_argument("--plan-json", metavar="FILE", help="fly the waypoints of a saved 'uavgso plan --json' result "
                                                       "instead of planning again")
    add_planner_options(p)
    p.add_argument("--connection", required=True, metavar="CONN", help=CONNECTION_HELP)
    p.add_argument("--baud", type=argtypes.count, metavar="N", help="serial baud rate (for a device path)")
    p.add_argument("--backend", choices=("pymavlink", "mavsdk"), default="pymavlink",
                   help="how to talk to the vehicle (default pymavlink)")
    p.add_argument("--autopilot", choices=("px4", "ardupilot"), help="the autopilot's kind (default: detected)")
    p.add_argument("--rate-hz", type=argtypes.positive, default=20.0, metavar="HZ",
                   help="setpoints per second of vehicle time (default 20; PX4 needs > 2)")
    p.add_argument("--arm", action="store_true", help="arm and take off to the start's height first (offboard; "
                                                      "--mode auto always arms and takes off with the mission)")
    p.add_argument("--takeoff-m", type=argtypes.positive, metavar="M",
                   help="with --arm: take off to this height above home (default: the start's height, at least "
                        "1 m); the lead-in then flies to the start")
    p.add_argument("--trajectory", choices=TRAJECTORY_MODES, metavar="|".join(TRAJECTORY_MODES),
                   help="the trajectory flown (default: the mission's flight.trajectory, smooth unless it says "
                        "otherwise): smooth, time-optimal and jerk-limited through the flight path without "
                        "stopping, its corners rounded clear of the inflated obstacles; blend, the earlier non-stop "
                        "quintic (on PX4 SITL the vehicle overshot its corners by half a metre); rest or paper, the "
                        "paper's quintic, stopping at every waypoint, exactly on the straight legs")
    p.add_argument("--accel", action=argparse.BooleanOptionalAction, default=True,
                   help="send acceleration feed-forward too (default; --no-accel: position and velocity only)")
    p.add_argument("--corridor-m", type=argtypes.non_negative, metavar="M",
                   help="hold and fail (exit 7) when the vehicle strays farther than this from the planned path "
                        "(default: the mission's flight.corridor_m, else its safety_margin_m)")
    p.add_argument("--correction-gain", type=argtypes.non_negative, default=0.6, metavar="G",
                   help="integral gain (1/s) of the correction that removes the vehicle's slow offset from the "
                        "trajectory (default 0.6; 0 turns it off)")
    p.add_argument("--correction-p", type=argtypes.non_negative, default=0.0, metavar="K",
                   help="proportional gain of that correction on the vehicle's current error across the path "
                        "(default 0: off; it adds to the autopilot's own position gain)")
    p.add_argument("--yaw", default="path", metavar="path|DEG",
                   help="yaw along the path (default) or fixed, in degrees from north (clockwise); --mode auto "
                        "always flies a fixed heading (DEG, north for 'path')")
    p.add_argument("--origin", choices=("auto", "global", "here", "identity"), default="auto",
                   help="how the plan's home maps to the vehicle's local frame: auto (GPS_GLOBAL_ORIGIN and the "
                        "ground under the vehicle, or its home when it is already armed; without a global origin, "
                        "HOME_POSITION's geodetic and local positions when armed, else here), global (the global "
                        "origin, or fail), here (the vehicle stands, or flies, above the plan's start; when armed "
                        "its ground is its HOME_POSITION's local height), identity (its local origin is the "
                        "plan's home)")
    p.add_argument("--speedup", type=argtypes.positive, default=1.0, metavar="K",
                   help="the vehicle's clock runs K times faster than wall time (a simulation's --speedup; "
                        "default 1, as for real vehicles and SITL)")
    p.add_argument("--timeout-s", type=argtypes.positive, default=10.0, metavar="S",
                   help="how long to wait for the vehicle's heartbeat (default 10)")
    p.add_argument("--link-timeout-s", type=argtypes.positive, default=1.5, metavar="S",
                   help="abort (hold) after this long without heartbeat or position (default 1.5)")
    p.add_argument("--max-lead-in-m", type=argtypes.non_negative, default=10.0, metavar="M",
                   help="longest lead-in from the vehicle to the plan's start (default 10)")
    p.add_argument("--signing-key", metavar="FILE", help="MAVLink 2 signing key file (pymavlink backend)")
    p.add_argument("--json", action="store_true", help="print the report as one JSON object")
    p.set_defaults(func=run_fly)


def load_flight_plan(args: argparse.Namespace) -> tuple[Any, Any, Any]:
    """(spec, world, trajectory) from the mission file and, with --plan-json, its saved waypoints."""
    from ..mission_file import load_mission

    spec = load_mission(args.mission)
    if args.plan_json is None:
        from ..pipeline import run_pipeline

        out = run_pipeline(spec, args.planner, args.seed, **planner_overrides(args))
        return spec, out.problem.world, out.trajectory
    return spec, *trajectory_from_json(spec, Path(args.plan_json))


def trajectory_from_json(spec: Any, path: Path) -> tuple[Any, Any]:
    """(world, trajectory) through the waypoints of a ``uavgso plan --json`` file made for ``spec``."""
    import numpy as np

    from ..geometry import World
    from ..trajectory import plan_trajectory

    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise UsageError(f"{path}: cannot read ({exc.strerror or exc})") from None
    except json.JSONDecodeError as exc:
        raise UsageError(f"{path}: not JSON (line {exc.lineno})") from None
    if not isinstance(data, dict) or not data.get("waypoints"):
        raise UsageError(f"{path}: no waypoints (is it the output of 'uavgso plan --json' for a planned path?)")
    if data.get("mission") not in (None, spec.name):
        raise UsageError(f"{path}: planned for mission {data.get('mission')!r}, not {spec.name!r}")
    waypoints = np.asarray(data["waypoints"], dtype=np.float64)
    if waypoints.ndim != 2 or waypoints.shape[1] != 3:
        raise UsageError(f"{path}: waypoints must be a list of [x, y, z]")
    world = World.from_spec(spec)
    trajectory = plan_trajectory(waypoints, world, spec.vehicle, mode=spec.flight.trajectory)
    saved = (data.get("trajectory") or {}).get("duration_s")
    # (the waypoints come back rounded to micrometres: the smooth time law may then differ by milliseconds)
    if saved is not None and abs(float(saved) - trajectory.duration_s) > 1e-6 + 1e-3 * trajectory.duration_s:
        log.warning("the rebuilt trajectory lasts %.3f s, the saved one %.3f s (different limits?)",
                    trajectory.duration_s, float(saved))
    return world, trajectory


def make_backend(args: argparse.Namespace) -> "OffboardBackend":
    """The (unopened) backend the options describe."""
    from ..link.address import parse_address

    address = parse_address(args.connection, baud=args.baud)
    if args.timeout_s <= 0:
        raise UsageError(f"--timeout-s must be positive, got {args.timeout_s:g}")
    if args.backend == "mavsdk":
        from ..offboard.mavsdk_backend import MavsdkBackend

        if args.signing_key:
            raise UsageError("--signing-key works with the pymavlink backend only")
        return MavsdkBackend(address.to_mavsdk_url(), autopilot=args.autopilot, connect_timeout_s=args.timeout_s,
                             acceleration=args.accel)
    from ..link.connection import Connection
    from ..link.signing import load_signing_key
    from ..offboard.pymavlink_backend import PymavlinkBackend

    key = load_signing_key(args.signing_key) if args.signing_key else None
    conn = Connection(address, heartbeat_timeout_s=args.timeout_s, autopilot=args.autopilot, signing_key=key)
    return PymavlinkBackend(conn, acceleration=args.accel)


def flight_options(args: argparse.Namespace, acceptance_radius_m: float) -> Any:
    from ..offboard.flight import FlightOptions, stream_options

    if not args.speedup > 0:
        raise UsageError(f"--speedup must be positive, got {args.speedup:g}")
    if not args.link_timeout_s > 0:
        raise UsageError(f"--link-timeout-s must be positive, got {args.link_timeout_s:g}")
    yaw: str | float = args.yaw
    if yaw != "path":
        try:
            yaw = float(yaw)
        except ValueError:
            raise UsageError(f"--yaw must be 'path' or a number of degrees, got {args.yaw!r}") from None
    from ..offboard.correction import CorrectionOptions
    from ..trajectory import ALIASES

    for flag, value in (("--correction-gain", args.correction_gain), ("--correction-p", args.correction_p)):
        if not (value >= 0 and math.isfinite(value)):
            raise UsageError(f"{flag} must be a finite number >= 0, got {value:g}")
    stream = stream_options(args.rate_hz, args.speedup, acceptance_radius_m=acceptance_radius_m,
                            link_timeout_s=args.link_timeout_s,
                            correction=CorrectionOptions(gain_per_s=args.correction_gain,
                                                     proportional=args.correction_p))
    return FlightOptions(stream=stream, arm=args.arm, yaw=yaw, acceleration=args.accel, origin=args.origin,
                         max_lead_in_m=args.max_lead_in_m, corridor_m=args.corridor_m, takeoff_height_m=args.takeoff_m,
                         trajectory_mode=ALIASES.get(args.trajectory, args.trajectory))


def print_report(report: Any, safety_margin_m: float, as_json: bool) -> int:
    """Print a flight report (offboard or AUTO); exit 7 if it was unsafe (the watch holds at the first
    stray position, so this catches only what came after it), else 0."""
    if as_json:
        print(json.dumps(report.to_json()))
    else:
        for line in report.lines():
            print(line)
    if not report.safe:
        print(f"uavgso: error: unsafe flight: {report.track_points_in_obstacles} track points inside obstacles "
              f"inflated by {safety_margin_m:g} m, deviation up to {report.max_deviation_m:.2f} m "
              f"(corridor {report.corridor_m:g} m)", file=sys.stderr)
        return 7
    return 0


def _stopped_by(exc: BaseException) -> str:
    return "terminated (SIGTERM)" if isinstance(exc, Terminated) else "interrupted"


def corridor_bound(args: argparse.Namespace, spec: Any) -> float:
    """The corridor half-width a flight is watched against: --corridor-m, else the mission's."""
    bound = spec.corridor_m if args.corridor_m is None else float(args.corridor_m)
    if not (bound > 0 and bound < float("inf")):
        source = "--corridor-m" if args.corridor_m is not None else "the mission's corridor (flight.corridor_m or " \
                                                                   "safety_margin_m)"
        raise UsageError(f"{source} must be a positive number of metres, got {bound:g}")
    return bound


def run_fly(args: argparse.Namespace) -> int:
    from ..offboard.flight import OffboardFlight

    if args.mode == "auto":
        return run_fly_auto(args)
    spec, world, trajectory = load_flight_plan(args)
    options = flight_options(args, spec.vehicle.acceptance_radius_m)
    backend = make_backend(args)
    progress = FlightProgress(sys.stderr)

    def stage(text: str) -> None:
        progress.done()
        print(f"fly: {text}", file=sys.stderr, flush=True)

    backend.open()
    try:
        stage(f"connected to {backend.autopilot} through {backend.name} on {args.connection}")
        flight = OffboardFlight(backend, spec, world, trajectory, options, on_progress=progress, on_stage=stage)
        try:
            report = flight.run()
        except KeyboardInterrupt as exc:
            progress.done()
            ending = {True: "the vehicle was commanded to hold and the setpoint stream stopped",
                      False: "hold was commanded but not confirmed and the setpoint stream stopped, so the "
                             "vehicle's own failsafe takes over",
                      None: "the vehicle was not armed"}[flight.hold_confirmed]
            print(f"uavgso: {_stopped_by(exc)}: {ending}", file=sys.stderr)
            return interrupted_exit_code(exc)
        finally:
            progress.done()
    finally:
        backend.close()
    return print_report(report, spec.safety_margin_m, args.json)


def run_fly_auto(args: argparse.Namespace) -> int:
    """``fly --mode auto``: plan, compile for the autopilot's navigation, upload + verify, arm, fly, report."""
    from ..link.address import parse_address
    from ..link.connection import Connection
    from ..link.signing import load_signing_key
    from ..offboard.auto_flight import AutoFlight, AutoOptions
    from ..offboard.mission_flight import MissionAborted
    from ..offboard.pymavlink_backend import PymavlinkBackend

    if args.backend != "pymavlink":
        raise UsageError("--mode auto flies through the pymavlink backend only (leave out --backend mavsdk)")
    if args.timeout_s <= 0:
        raise UsageError(f"--timeout-s must be positive, got {args.timeout_s:g}")
    if not args.link_timeout_s > 0:
        raise UsageError(f"--link-timeout-s must be positive, got {args.link_timeout_s:g}")
    yaw = 0.0
    if args.yaw != "path":
        try:
            yaw = float(args.yaw)
        except ValueError:
            raise UsageError(f"--yaw must be 'path' or a number of degrees, got {args.yaw!r}") from None
    from ..mission_file import load_mission

    address = parse_address(args.connection, baud=args.baud)
    corridor = corridor_bound(args, load_mission(args.mission))  # before planning: a usage error is quick
    spec, _world, trajectory = load_flight_plan(args)
    options = AutoOptions(corridor_m=corridor, time_scale=args.speedup,
                          link_timeout_s=args.link_timeout_s, max_lead_in_m=args.max_lead_in_m, yaw_deg=yaw)
    key = load_signing_key(args.signing_key) if args.signing_key else None
    conn = Connection(address, heartbeat_timeout_s=args.timeout_s, autopilot=args.autopilot, signing_key=key)
    backend = PymavlinkBackend(conn)
    status = StatusLine(sys.stderr)

    def stage(text: str) -> None:
        status.clear()
        print(f"fly: {text}", file=sys.stderr, flush=True)

    planned = trajectory.report.min_clearance_m if trajectory.report is not None else None
    backend.open()
    try:
        stage(f"connected to {backend.autopilot} on {args.connection}; corridor {options.corridor_m:g} m, "
              f"safety margin {spec.safety_margin_m:g} m")
        flight = AutoFlight(backend, spec, trajectory.waypoints, options, planned_min_clearance_m=planned,
                            on_stage=stage, on_progress=lambda text: status.show(f"auto: {text}"))
        try:
            report = flight.run()
        except MissionAborted as exc:
            status.clear()
            partial = getattr(exc, "auto_report", None)
            if partial is not None and args.json:
                print(json.dumps({**partial.to_json(), "error": str(exc)}))
            raise
        except KeyboardInterrupt as exc:
            status.clear()
            ending = "the vehicle was not armed"
            if backend.status().armed:
                held = backend.hold(urgent=True).wait(1.0)
                ending = ("the vehicle was commanded to hold" if held else
                          "hold was commanded but not confirmed: the vehicle may still fly its mission")
            print(f"uavgso: {_stopped_by(exc)}: {ending}", file=sys.stderr)
            return interrupted_exit_code(exc)
        finally:
            status.clear()
    finally:
        backend.close()
    return print_report(report, spec.safety_margin_m, args.json)
