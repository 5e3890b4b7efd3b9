"""Upload + verify over loopback UDP through a lossy proxy, against the fake autopilot and MAVSDK's server.

Every run starts a vehicle (the project's fake autopilot, PX4 or ArduPilot flavour, or MAVSDK 4's own
MissionRawServer as an independent implementation), puts a :class:`~uavgso.sim.lossy_proxy.LossyUdpProxy`
between it and the link uavgso's CLI uses (a thread relaying UDP on 127.0.0.1 that drops each datagram,
each way, with a seeded ``numpy.random.Generator``; seed = run number), and times ``upload_plan(verify=True)``
with the CLI's default RetryPolicy: mission and fence uploaded, then both read back and compared. A run
counts as verified only if upload_plan returned; any failure is printed with its message.

Cases: ``map1`` (``missions/map1.yaml`` compiled for the vehicle's autopilot: 7 mission + 4 fence items
for PX4, 8 + 4 for ArduPilot), ``NNN`` (a hand-built mission of NNN items and a 4-vertex fence).
``--faults`` runs instead the older table: the fake's own fault injection (no proxy), mission sizes x losses.

    python benchmarks/bench_upload.py                                     # map1 at 30 %, 10 runs, each peer
    python benchmarks/bench_upload.py --case 300 --loss 0.2 --runs 3 --peers fake-px4,mavsdk
    python benchmarks/bench_upload.py --faults --runs 3 --sizes 10,100 --losses 0,0.2
"""

from __future__ import annotations

import argparse
import contextlib
import os
import random
import statistics
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")

import numpy as np  # noqa: E402

from uavgso.errors import LinkError  # noqa: E402
from uavgso.link.connection import Connection  # noqa: E402
from uavgso.sim.fake_autopilot import FakeAutopilot  # noqa: E402
from uavgso.sim.faults import FaultConfig  # noqa: E402
from uavgso.sim.lossy_proxy import LossyUdpProxy  # noqa: E402
from uavgso.sim.testing import free_udp_port, sample_fence, sample_mission  # noqa: E402
from uavgso.link.transfer import PlanUploadReport, RetryPolicy, upload_plan  # noqa: E402
from uavgso.mission.items import MissionPlan  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
PEERS = ("fake-px4", "fake-ardupilot", "mavsdk")


@dataclass(frozen=True)
class Run:
    seconds: float
    report: PlanUploadReport | None
    error: str = ""


@contextlib.contextmanager
def vehicle(peer: str) -> Iterator[tuple[int, str]]:
    """(UDP port the vehicle listens on, its autopilot profile)."""
    if peer.startswith("fake-"):
        autopilot = peer.removeprefix("fake-")
        with FakeAutopilot(autopilot) as fake:
            yield fake.port, autopilot
        return
    import mavsdk
    from mavsdk import ComponentType, Configuration, ConnectionResult, Mavsdk
    from mavsdk.plugins.mission_raw_server import MissionRawServer

    mavsdk.log_subscribe(lambda *_args: True)  # MAVSDK logs every Busy and timeout to stdout otherwise
    port = free_udp_port()
    sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.AUTOPILOT))
    try:
        if sdk.add_any_connection(f"udpin://127.0.0.1:{port}") != ConnectionResult.SUCCESS:
            raise RuntimeError("MAVSDK could not listen")
        server = MissionRawServer(sdk.server_component())
        server.subscribe_incoming_mission(lambda *_args: None)
        yield port, "px4"  # MAVSDK's server stores items as sent, as PX4 does; its heartbeat says GENERIC
    finally:
        sdk.destroy()


def plan_for(case: str, autopilot: str) -> MissionPlan:
    if case == "map1":
        from uavgso.mission.source import load_mission_plan

        return load_mission_plan(str(ROOT / "missions" / "map1.yaml"), autopilot=autopilot)
    return MissionPlan(mission=sample_mission(int(case), autopilot), fence=sample_fence(), autopilot=autopilot)


def proxy_run(peer: str, plan_of: dict[str, MissionPlan], case: str, loss: float, seed: int) -> Run:
    with vehicle(peer) as (port, autopilot):
        plan = plan_of.setdefault(autopilot, plan_for(case, autopilot))
        rng = np.random.default_rng(seed)
        with LossyUdpProxy(port, loss_up=loss, loss_down=loss, rng=rng) as proxy:
            with Connection(proxy.gcs_address, autopilot=autopilot, heartbeat_timeout_s=30) as link:
                started = time.perf_counter()
                try:
                    report = upload_plan(link, plan, policy=RetryPolicy())
                except LinkError as exc:
                    return Run(time.perf_counter() - started, None, str(exc))
                return Run(time.perf_counter() - started, report)


def proxy_table(args: argparse.Namespace) -> None:
    peers = [p for p in args.peers.split(",") if p]
    unknown = set(peers) - set(PEERS)
    if unknown:
        raise SystemExit(f"unknown peers {sorted(unknown)}; choose from {', '.join(PEERS)}")
    print(f"upload_plan + verify through a lossy loopback UDP proxy, {args.loss:.0%} lost each way, "
          f"{args.runs} runs (proxy seeds 0..{args.runs - 1}), default RetryPolicy")
    print("| peer | case | items (mission + fence) | verified | median s | worst s | resent median / max "
          "| restarts | final ACKs settled by read-back |")
    print("|---|---|---|---|---|---|---|---|---|")
    for peer in peers:
        plan_of: dict[str, MissionPlan] = {}
        runs = [proxy_run(peer, plan_of, args.case, args.loss, seed) for seed in range(args.runs)]
        plan = next(iter(plan_of.values()))
        good = [r for r in runs if r.report is not None]
        times = [r.seconds for r in good]
        resent = [sum(u.resends for u in r.report.uploads) for r in good]
        restarts = sum(u.restarts for r in good for u in r.report.uploads)
        read_back = sum(u.read_back for r in good for u in r.report.uploads)
        cells = (f"{statistics.median(times):.1f} | {max(times):.1f} | {statistics.median(resent):.0f} / "
                 f"{max(resent)}" if good else "- | - | -")
        print(f"| {peer} | {args.case} | {len(plan.mission)} + {len(plan.fence)} | {len(good)}/{len(runs)} | "
              f"{cells} | {restarts} | {read_back} |", flush=True)
        for seed, run in enumerate(runs):
            if run.report is None:
                print(f"  seed {seed} failed after {run.seconds:.1f} s: {run.error}")


def faults_table(args: argparse.Namespace) -> None:
    """The fake's own fault injection (no proxy): mission sizes x losses, a few seeds each."""
    policy = RetryPolicy()
    sizes = [int(s) for s in args.sizes.split(",")]
    losses = [float(x) for x in args.losses.split(",")]
    print(f"upload + verify over 127.0.0.1 UDP, fake PX4 dropping packets itself, {args.runs} runs per case")
    print("| items | loss each way | verified | median s | worst s | items/s | resent (median) |")
    print("|---|---|---|---|---|---|---|")
    for loss in losses:
        for n in sizes:
            times, resent, failures = [], [], []
            for run in range(args.runs):
                plan = MissionPlan(mission=sample_mission(n), fence=sample_fence(), autopilot="px4")
                with FakeAutopilot("px4", faults=FaultConfig.lossy(loss), rng=random.Random(1000 * run + n)) as fake:
                    with Connection(fake.gcs_address, heartbeat_timeout_s=15) as link:
                        started = time.perf_counter()
                        try:
                            report = upload_plan(link, plan, policy=policy)
                        except LinkError as exc:
                            failures.append(str(exc))
                            continue
                        times.append(time.perf_counter() - started)
                        resent.append(sum(r.resends for r in report.uploads))
            if times:
                median = statistics.median(times)
                print(f"| {n} | {loss:.0%} | {len(times)}/{args.runs} | {median:.2f} | {max(times):.2f} | "
                      f"{2 * n / median:.0f} | {statistics.median(resent):.0f} |", flush=True)
            else:
                print(f"| {n} | {loss:.0%} | 0/{args.runs} | - | - | - | - |")
            for why in failures:
                print(f"  failed: {why}")
    print("items/s counts both directions (upload and the verifying download).")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--case", default="map1", help="map1, or a number of mission items (default map1)")
    parser.add_argument("--loss", type=float, default=0.3, help="fraction of datagrams lost each way (default 0.3)")
    parser.add_argument("--runs", type=int, default=10, help="runs per peer (proxy seeds 0..N-1; default 10)")
    parser.add_argument("--peers", default=",".join(PEERS), help=f"comma-separated, of {', '.join(PEERS)}")
    parser.add_argument("--faults", action="store_true", help="the fake's own fault injection table instead")
    parser.add_argument("--sizes", default="10,100,500", help="with --faults: mission sizes")
    parser.add_argument("--losses", default="0,0.2", help="with --faults: loss fractions (each way)")
    args = parser.parse_args()
    if args.case != "map1" and not args.case.isdigit():
        raise SystemExit("--case is map1 or a number of items")
    faults_table(args) if args.faults else proxy_table(args)


if __name__ == "__main__":
    main()
