"""Offboard setpoint timing jitter, measured where it matters: at the receiving (simulated) vehicle.

For each backend (pymavlink, MAVSDK) and rate (20 and 50 Hz) it flies a short straight trajectory of
Map 1 (4 m east at 1 m height, real time: speed-up 1) against the simulated PX4 vehicle on loopback UDP,
and takes the arrival times the vehicle recorded for the trajectory's setpoints (MAVSDK's own 20 Hz
repeats of the last setpoint are left out: they carry the same setpoint again). It prints the interval
error |dt - 1/rate| at the 50th and 99th percentile and its maximum, the achieved rate, and the late ticks
the sender's scheduler reported.

    python benchmarks/bench_offboard.py                 # both backends, 20 and 50 Hz, 1 run each
    python benchmarks/bench_offboard.py --runs 3 --rates 20,50,100 --backends pymavlink
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("MAVLINK20", "1")

import numpy as np  # noqa: E402

from uavgso.geometry import World  # noqa: E402
from uavgso.link.connection import Connection  # noqa: E402
from uavgso.offboard.flight import FlightOptions, OffboardFlight, stream_options  # noqa: E402
from uavgso.offboard.mavsdk_backend import MavsdkBackend  # noqa: E402
from uavgso.offboard.pymavlink_backend import PymavlinkBackend  # noqa: E402
from uavgso.offboard.setpoints import rest_to_rest  # noqa: E402
from uavgso.offboard.testing import distinct, sim_at_start  # noqa: E402
from uavgso.mission_file import load_mission  # noqa: E402

MISSION = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "missions", "map1.yaml")


def one_run(backend_name: str, rate_hz: float) -> dict[str, float]:
    spec = load_mission(MISSION)
    world = World.from_spec(spec)
    start = np.array(spec.start, dtype=np.float64)
    trajectory = rest_to_rest(start, start + [4.0, 0.0, 0.0], 2.0, 1.0)
    fake, sim = sim_at_start(spec, "px4", speedup=1.0)
    with fake:
        if backend_name == "mavsdk":
            backend = MavsdkBackend(f"udpout://127.0.0.1:{fake.port}", connect_timeout_s=5.0)
        else:
            backend = PymavlinkBackend(Connection(fake.gcs_address, heartbeat_timeout_s=5.0))
        backend.open()
        try:
            flight = OffboardFlight(backend, spec, world, trajectory,
                                    FlightOptions(stream=stream_options(rate_hz, 1.0), arm=True),
                                    on_stage=lambda _text: None)
            report = flight.run()
            log = flight.stream_log
        finally:
            backend.close()
    assert log is not None
    phase = next(p for p in log.phases if p.name == "trajectory")
    received = [s for s in sim.setpoints if phase.started_wall_s <= s.wall_s <= phase.ended_wall_s + 0.002]
    ours = distinct(received)
    arrivals = np.array([s.wall_s for s in ours])
    error_ms = np.abs(np.diff(arrivals) - 1.0 / rate_hz) * 1000.0
    return {"p50_ms": float(np.percentile(error_ms, 50)), "p99_ms": float(np.percentile(error_ms, 99)),
            "max_ms": float(error_ms.max()), "rate_hz": (len(ours) - 1) / (arrivals[-1] - arrivals[0]),
            "setpoints": float(len(ours)), "repeats": float(len(received) - len(ours)),
            "late": float(report.late_ticks), "skipped": float(report.skipped_ticks)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=1)
    parser.add_argument("--rates", default="20,50", help="comma-separated setpoint rates (Hz)")
    parser.add_argument("--backends", default="pymavlink,mavsdk")
    args = parser.parse_args()
    rates = [float(r) for r in args.rates.split(",")]
    print(f"{'backend':<10} {'rate':>5} {'runs':>4} {'p50 |dt-T|':>11} {'p99 |dt-T|':>11} {'max':>8} "
          f"{'achieved':>9} {'late':>5} {'skipped':>7} {'repeats':>7}")
    started = time.monotonic()
    for backend in args.backends.split(","):
        for rate in rates:
            runs = [one_run(backend, rate) for _ in range(args.runs)]
            med = {k: float(np.median([r[k] for r in runs])) for k in runs[0]}
            print(f"{backend:<10} {rate:>4g}Hz {args.runs:>4} {med['p50_ms']:>8.2f} ms {med['p99_ms']:>8.2f} ms "
                  f"{med['max_ms']:>5.1f} ms {med['rate_hz']:>6.2f} Hz {med['late']:>5.0f} {med['skipped']:>7.0f} "
                  f"{med['repeats']:>7.0f}", flush=True)
    print(f"({time.monotonic() - started:.0f} s; |dt-T| is the error of each interval between consecutive "
          f"setpoints as they arrived at the vehicle; repeats = MAVSDK's own resends, excluded)")


if __name__ == "__main__":
    main()
