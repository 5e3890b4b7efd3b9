"""``uavgso demo``: the whole job on one machine with no hardware, against the built-in simulated vehicle.

Stages (one line each on stdout, then the offboard report): start the simulated vehicle on loopback
(a thread in this process, sped up), plan Map 1 (``uavgso/data/map1.yaml``, or ``--mission``), export the
QGC ``.plan``, upload and verify it, fly it in AUTO (until the goal's MISSION_ITEM_REACHED and, after
its RTL, the landing), fly the same trajectory offboard (pymavlink, or MAVSDK with ``--backend mavsdk``),
and draw planned vs flown tracks (top and side views). Any failed stage ends the demo with its exit code.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from ..errors import UavgsoError, UsageError
from ..sim.config import AUTO_PROFILE, PROFILES, resolve_profile
from . import argtypes
from .fly import FlightProgress

EXAMPLES = """examples:
  uavgso demo                                   # writes ./uavgso-demo/map1.plan and flight.png
  uavgso demo --backend mavsdk --autopilot ardupilot --output-dir /tmp/demo
  uavgso demo --sim-profile auto                # a vehicle that flies like PX4 SIH (or ArduPilot SITL)
"""
STAGES = 7
#: The demo's vehicle. Not yet "auto": flown by today's ground station, the PX4-SIH-like vehicle strays
#: out of Map 1's 0.6 m corridor and is held (exit 7) in most runs; docs/simulated-vehicle.md has the figures.
DEMO_PROFILE = "ideal"


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the demo command."""
    p = subparsers.add_parser("demo", help="plan, export, upload and fly Map 1 on a built-in simulated vehicle",
                              description="Run the whole pipeline against a simulated vehicle on 127.0.0.1: "
                                          "plan, export .plan, upload + verify, fly in AUTO, fly offboard, "
                                          "and draw planned vs flown tracks.",
                              epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--output-dir", default="uavgso-demo", metavar="DIR", help="where to write (default ./uavgso-demo)")
    p.add_argument("--mission", metavar="FILE", help="mission YAML (default: the bundled Map 1)")
    p.add_argument("--autopilot", choices=("px4", "ardupilot"), default="px4", help="vehicle flavour (default px4)")
    p.add_argument("--backend", choices=("pymavlink", "mavsdk"), default="pymavlink",
                   help="offboard backend (default pymavlink)")
    p.add_argument("--speedup", type=argtypes.positive, default=5.0, metavar="K",
                   help="the simulation runs K times faster than real time (default 5)")
    p.add_argument("--rate-hz", type=argtypes.positive, default=20.0, metavar="HZ", help="setpoints per vehicle second (default 20)")
    p.add_argument("--seed", type=argtypes.seed, help="planner seed (default: the mission's)")
    p.add_argument("--sim-profile", choices=(AUTO_PROFILE, *PROFILES), default=DEMO_PROFILE, metavar="NAME",
                   help=f"how the simulated vehicle flies: auto (px4-sih or ardupilot-sitl after --autopilot: lag, "
                        f"estimator drift and limits as measured on that SITL autopilot), px4-sih, ardupilot-sitl, or "
                        f"ideal (tracks setpoints within centimetres); default {DEMO_PROFILE} (the PX4-like vehicle "
                        f"leaves Map 1's 0.6 m corridor: see docs/simulated-vehicle.md)")
    p.add_argument("--sim-seed", type=argtypes.seed, default=0, metavar="N",
                   help="seed of the simulated vehicle's estimator drift (default 0)")
    p.set_defaults(func=run_demo)


@dataclass
class _Stage:
    detail: str = ""


class _Stages:
    """Numbered one-line stage reports: ``[3/7] export   uavgso-demo/map1.plan ... ok (0.0 s)``."""

    def __init__(self) -> None:
        self.n = 0

    @contextmanager
    def run(self, name: str) -> Iterator[_Stage]:
        self.n += 1
        stage = _Stage()
        started = time.monotonic()
        try:
            yield stage
        except UavgsoError as exc:
            print(f"[{self.n}/{STAGES}] {name:<9} FAILED: {exc}", flush=True)
            raise
        print(f"[{self.n}/{STAGES}] {name:<9} {stage.detail} ... ok ({time.monotonic() - started:.1f} s)", flush=True)


def _mission_path(args: argparse.Namespace) -> Any:
    if args.mission:
        return Path(args.mission)
    return resources.files("uavgso").joinpath("data/map1.yaml")


def run_demo(args: argparse.Namespace) -> int:
    from ..link.connection import Connection
    from ..sim.fake_autopilot import FakeAutopilot
    from ..sim.vehicle import SimConfig, SimVehicle, spawn_below_start
    from ..link.transfer import upload_plan
    from ..mission.compiler import compile_plan
    from ..mission.items import GeoPoint
    from ..mission.planfile import write_plan
    from ..offboard.flight import FlightOptions, OffboardFlight, stream_options
    from ..offboard.mission_flight import describe, fly_mission
    from ..offboard.pymavlink_backend import PymavlinkBackend
    from ..pipeline import run_pipeline
    from ..mission_file import load_mission

    out_dir = Path(args.output_dir)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"{out_dir}: cannot create the output directory ({exc.strerror or exc})") from None
    source = _mission_path(args)
    spec = load_mission(source)
    stages = _Stages()
    started = time.monotonic()
    home = GeoPoint(spec.home.lat_deg, spec.home.lon_deg, spec.home.alt_amsl_m)
    fake = FakeAutopilot(args.autopilot, address="udpin:127.0.0.1:0", home=home)
    profile = resolve_profile(args.sim_profile, args.autopilot)
    sim = SimVehicle(fake, SimConfig.profile(profile, speedup=args.speedup, spawn=spawn_below_start(spec),
                                             seed=args.sim_seed))
    with stages.run("vehicle") as st:
        fake.start()
        st.detail = (f"simulated {args.autopilot} multicopter ({profile}) on 127.0.0.1:{fake.port}, clock "
                     f"{args.speedup:g}x, standing below the start")
    try:
        with stages.run("plan") as st:
            out = run_pipeline(spec, seed=args.seed)
            rep = out.trajectory.report
            st.detail = (f"{spec.name}: {out.result.planner} seed {out.result.seed}, {len(out.waypoints)} waypoints, "
                         f"trajectory {rep.duration_s:.1f} s, min clearance {rep.min_clearance_m:.2f} m")
        with stages.run("export") as st:
            plan = compile_plan(out.waypoints, spec, autopilot=args.autopilot)
            plan_path = write_plan(plan, out_dir / f"{spec.name}.plan")
            st.detail = f"{plan_path} ({len(plan.mission)} mission items, {len(plan.fence)} fence items)"
        conn = Connection(fake.gcs_address, heartbeat_timeout_s=5.0)
        backend = PymavlinkBackend(conn, acceleration=True)  # feed-forward, as 'uavgso fly' sends by default
        backend.open()
        try:
            with stages.run("upload") as st:
                up = upload_plan(conn, plan)
                st.detail = f"{len(plan.mission)} mission and {len(plan.fence)} fence items, verified={up.verified}"
            with stages.run("mission") as st:
                mission = fly_mission(backend, plan, time_scale=args.speedup)
                st.detail = f"AUTO: {describe(mission)}"
        finally:
            if args.backend == "mavsdk":
                backend.close()
        with stages.run("offboard") as st:
            if args.backend == "mavsdk":
                from ..offboard.mavsdk_backend import MavsdkBackend

                backend = MavsdkBackend(f"udpout://127.0.0.1:{fake.port}", connect_timeout_s=5.0, acceleration=True)
                backend.open()
            try:
                options = FlightOptions(stream=stream_options(args.rate_hz, args.speedup,
                                                              acceptance_radius_m=spec.vehicle.acceptance_radius_m),
                                        arm=True)
                progress = FlightProgress(sys.stderr)
                flight = OffboardFlight(backend, spec, out.problem.world, out.trajectory, options,
                                        on_progress=progress, on_stage=lambda _text: None)
                report = flight.run()
                progress.done()
            finally:
                backend.close()
            st.detail = (f"{report.backend}: {report.trajectory_s:.1f} s trajectory, tracking error max "
                         f"{report.tracking_max_m:.2f} m, RMS {report.tracking_rms_m:.2f} m, goal "
                         f"{report.goal_distance_m:.2f} m away, ended in {report.final_mode}")
        with stages.run("picture") as st:
            from ..offboard.figure import save_flight_figure

            frame = flight.frame
            assert frame is not None
            to_goal = mission.track_to_goal_ned
            auto_enu = frame.ned_to_enu(to_goal) if len(to_goal) else to_goal
            picture = save_flight_figure(out, auto_enu, report.flown_enu, out_dir / "flight.png")
            st.detail = f"{picture} (planned vs flown, top and side views)"
    finally:
        fake.stop()
    del sim  # the simulation lives in the fake's thread, which has stopped
    print("report:")
    for line in report.lines():
        print(f"  {line}")
    print(f"demo finished in {time.monotonic() - started:.1f} s: {plan_path}, {picture}")
    return 0
