"""``uavgso fake-autopilot``: run the fake MAVLink vehicle in the foreground (for demos and scripts)."""

from __future__ import annotations

import argparse
import logging
import sys
import threading

from ..errors import UsageError
from ..sim.config import AUTO_PROFILE, PROFILES
from . import argtypes

log = logging.getLogger(__name__)

EXAMPLES = """examples:
  uavgso fake-autopilot --connection udpin:127.0.0.1:14555 --autopilot px4
      then: uavgso upload out/map1.plan --connection udpout:127.0.0.1:14555
  uavgso fake-autopilot --connection udpout:127.0.0.1:14550 --autopilot px4      # sends to a GCS, like PX4 SITL
  uavgso fake-autopilot --connection tcpin:127.0.0.1:5760 --autopilot ardupilot --drop 0.2 --seed 7
  uavgso fake-autopilot --connection udpin:127.0.0.1:14555 --autopilot px4 --reject DENIED
"""


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the fake-autopilot command."""
    p = subparsers.add_parser("fake-autopilot", help="run a fake PX4/ArduPilot vehicle for testing uploads",
                              description="A MAVLink vehicle (system 1, component 1) that stores missions, "
                                          "fences and rally points, with optional packet loss and refusals. "
                                          "Runs until Ctrl-C (or --duration-s).",
                              epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--connection", required=True, metavar="CONN",
                   help="where to listen (udpin:, tcpin:) or send (udpout:, tcp:), as for upload")
    p.add_argument("--baud", type=argtypes.count, metavar="N", help="serial baud rate (for a device path)")
    p.add_argument("--autopilot", choices=("px4", "ardupilot"), default="px4", help="flavour (default px4)")
    p.add_argument("--drop", type=float, default=0.0, metavar="F", help="fraction of packets lost each way (0..1)")
    p.add_argument("--duplicate", type=float, default=0.0, metavar="F", help="fraction of sent packets doubled")
    p.add_argument("--delay-s", type=argtypes.non_negative, default=0.0, metavar="S", help="latency added to every sent packet")
    p.add_argument("--reject", metavar="RESULT",
                   help="refuse uploads and clears with this MAV_MISSION_RESULT (e.g. DENIED, NO_SPACE, 14)")
    p.add_argument("--max-items", type=argtypes.non_negative_int, metavar="N", help="refuse lists longer than N with NO_SPACE")
    p.add_argument("--signing-key", metavar="FILE", help="require MAVLink 2 signing with this key file")
    p.add_argument("--seed", type=argtypes.seed, default=0,
                   help="seed of the fault-injection RNG and, with --sim, of the vehicle's estimator drift (default 0)")
    p.add_argument("--duration-s", type=argtypes.non_negative, metavar="S", help="stop after S seconds")
    p.add_argument("--sim", action="store_true",
                   help="simulate a multicopter: modes, arming, takeoff, offboard setpoints, AUTO missions")
    p.add_argument("--speedup", type=argtypes.positive, default=1.0, metavar="K",
                   help="with --sim: the vehicle's clock runs K times faster than wall time (default 1); "
                        "fly it with 'uavgso fly --speedup K'")
    p.add_argument("--at-start", metavar="MISSION",
                   help="with --sim: stand on the ground below this mission file's start")
    p.add_argument("--sim-profile", choices=(AUTO_PROFILE, *PROFILES), default=AUTO_PROFILE, metavar="NAME",
                   help="with --sim: how the vehicle flies: px4-sih or ardupilot-sitl (lag, estimator drift and "
                        "limits measured on those SITL autopilots), ideal (tracks setpoints within centimetres), "
                        "auto (default: the one of --autopilot); see docs/simulated-vehicle.md")
    p.set_defaults(func=run_fake)


def run_fake(args: argparse.Namespace) -> int:
    import random

    from ..link.address import parse_address
    from ..sim.fake_autopilot import FakeAutopilot
    from ..sim.faults import FaultConfig
    from ..link.messages import parse_result
    from ..link.signing import load_signing_key
    from ..sim.config import resolve_profile

    address = parse_address(args.connection, baud=args.baud)
    reject = None
    if args.reject is not None:
        try:
            reject = parse_result(args.reject)
        except (KeyError, ValueError):
            raise UsageError(f"--reject {args.reject!r} is not a MAV_MISSION_RESULT (e.g. DENIED, NO_SPACE, "
                             "INVALID_SEQUENCE, or a number 1..15)") from None
    faults = FaultConfig(drop_in=args.drop, drop_out=args.drop, duplicate=args.duplicate, delay_s=args.delay_s,
                         reject=reject, max_items=args.max_items)
    key = load_signing_key(args.signing_key) if args.signing_key else None
    fake = FakeAutopilot(args.autopilot, address=address, faults=faults, rng=random.Random(args.seed),
                         signing_key=key)
    if args.sim:
        _attach_sim(fake, args)
    elif args.speedup != 1.0 or args.at_start or args.sim_profile != AUTO_PROFILE:
        raise UsageError("--speedup, --at-start and --sim-profile need --sim")
    stop = threading.Event()
    timer = None
    if args.duration_s is not None:
        timer = threading.Timer(max(0.0, args.duration_s), stop.set)
        timer.daemon = True
        timer.start()
    what = (f"simulated {args.autopilot} vehicle (speed-up {args.speedup:g}x), profile "
            f"{resolve_profile(args.sim_profile, args.autopilot)}," if args.sim else f"fake {args.autopilot} autopilot")
    print(f"{what} on {address} (Ctrl-C to stop)", file=sys.stderr, flush=True)
    try:
        fake.run(stop)
    except KeyboardInterrupt:
        pass
    finally:
        if timer is not None:
            timer.cancel()
    print(f"fake autopilot stopped: {fake.stats.received} messages in, {fake.stats.sent} out", file=sys.stderr)
    return 0


def _attach_sim(fake: object, args: argparse.Namespace) -> None:
    """Plug the simulated vehicle into the fake (uavgso.sim.vehicle)."""
    from ..sim.config import resolve_profile
    from ..sim.vehicle import SimConfig, SimVehicle, spawn_below_start

    spawn = None
    if args.at_start:
        from ..mission_file import load_mission

        spawn = spawn_below_start(load_mission(args.at_start))
    config = SimConfig.profile(resolve_profile(args.sim_profile, args.autopilot), speedup=args.speedup, spawn=spawn,
                               seed=args.seed)
    SimVehicle(fake, config)  # type: ignore[arg-type]
