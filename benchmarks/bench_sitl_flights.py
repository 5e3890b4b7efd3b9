"""Flights on the real SITL autopilots, measured by an independent witness: the table in docs/benchmarks.md.

For each autopilot (PX4 SIH, ArduCopter) and each of missions/flight/map1-3: ``uavgso fly`` offboard with
both backends (and ``--mode auto`` where that is available), with GLOBAL_POSITION_INT recorded on the
autopilot's other link. Prints one markdown row per flight: exit code, the flight's own report (deviation
from the planned path, tracking error against the setpoints in time) and the witness's view (deviation,
points inside the obstacles inflated by the safety margin, minimum clearance), and the wall time.

    python benchmarks/bench_sitl_flights.py [--autopilot px4|ardupilot] [--maps map1,map2] [--modes offboard,auto]
        [--fly-args '--correction-p 1']

Needs the SITL bundles (../shared/sitl, or UAVGSO_SITL_BUNDLES / UAVGSO_PX4_SITL / UAVGSO_ARDUPILOT_SITL, as
for the tests); each autopilot is started fresh through sitl/sitl.sh and stopped at the end.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.sitl.conftest import HOME  # noqa: E402
from tests.sitl.flights import (FLIGHT_MISSIONS, RTL_PARAMS, fly, planned_path, return_home, set_params,  # noqa: E402
                                wait_until_armable, witness_check)
from uavgso.mission_file import load_mission  # noqa: E402

LINKS = {"px4": ("udpin:127.0.0.1:14550", "udpin:127.0.0.1:14540", "udpin://127.0.0.1:14550"),
         "ardupilot": ("tcp:127.0.0.1:5760", "tcp:127.0.0.1:5762", "tcpout://127.0.0.1:5760")}


def start(kind: str, workdir: Path) -> None:
    env = dict(os.environ, PX4_HOME_LAT=str(HOME.lat_deg), PX4_HOME_LON=str(HOME.lon_deg),
               PX4_HOME_ALT=str(HOME.alt_m), HOME_LOC=f"{HOME.lat_deg},{HOME.lon_deg},{HOME.alt_m},0")
    args = [str(ROOT / "sitl" / "sitl.sh"), kind, "start", *(["-w"] if kind == "ardupilot" else []), str(workdir)]
    subprocess.run(args, env=env, check=True, timeout=1900)


def stop(kind: str, workdir: Path) -> None:
    subprocess.run([str(ROOT / "sitl" / "sitl.sh"), kind, "stop", str(workdir)], check=False, timeout=60)


def row(kind: str, mission: str, mode: str, flight, check, truth) -> str:
    r = flight.report or {}
    dev = (f"{r['max_deviation_m']:.2f} / {r['rms_deviation_m']:.2f}" if "max_deviation_m" in r
           else f"{r.get('max_deviation_m', float('nan')):.2f}" if r else "-")
    track = f"{r['tracking_max_m']:.2f} / {r['tracking_rms_m']:.2f}" if "tracking_max_m" in r else "-"
    errors = [line.removeprefix("uavgso: error: ") for line in flight.stderr.splitlines()
              if line.startswith("uavgso: error:")]
    note = errors[-1].split(";")[0] if errors else ""
    return (f"| {kind} | {mission} | {mode} | {flight.code} | {dev} | {track} | "
            f"{check.max_deviation_m:.2f} / {check.rms_deviation_m:.2f} | {check.inside} | {check.min_clearance_m:.2f} | "
            f"{_truth(truth)} | {r.get('corridor_m', '-')} | {flight.wall_s:.0f} s | {note} |")


def _truth(check) -> str:  # noqa: ANN001 - a WitnessCheck or None
    if check is None:
        return "- | - | -"
    return (f"{check.max_deviation_m:.2f} / {check.rms_deviation_m:.2f} | {check.inside} / {check.collisions} | "
            f"{check.min_clearance_m:.2f}")


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--autopilot", choices=("px4", "ardupilot"), action="append")
    p.add_argument("--maps", default="map1,map2,map3")
    p.add_argument("--modes", default="offboard-pymavlink,offboard-mavsdk,auto")
    p.add_argument("--fly-args", default="", help="more options for the offboard flights, e.g. '--correction-p 1'")
    args = p.parse_args()
    print("| autopilot | map | mode | exit | report: deviation max / RMS (m) | report: tracking max / RMS (m) | "
          "witness: deviation max / RMS (m) | witness: points inside | witness: min clearance (m) | "
          "truth: deviation max / RMS (m) | truth: points inside inflated / raw obstacles | truth: min clearance (m) | "
          "corridor (m) | wall | error |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for kind in args.autopilot or ["px4", "ardupilot"]:
        connection, witness, mavsdk_url = LINKS[kind]
        with tempfile.TemporaryDirectory(prefix=f"bench-{kind}-") as tmp:
            workdir = Path(tmp)
            start(kind, workdir)
            try:
                time.sleep(2.0)
                set_params(connection, RTL_PARAMS[kind], timeout_s=60.0)
                wait_until_armable(connection)
                for mission in args.maps.split(","):
                    path = FLIGHT_MISSIONS / f"{mission}.yaml"
                    spec = load_mission(path)
                    reference = planned_path(spec)
                    for mode in args.modes.split(","):
                        if mode == "auto":
                            flight = fly(connection, witness, path, "--mode", "auto")
                            # its fence stays on the vehicle, and PX4 held a later offboard flight of a wider
                            # map at it ("Geofence: approaching or outside geofence"): clear it
                            subprocess.run([sys.executable, "-m", "uavgso", "clear", "--connection", connection,
                                            "--type", "fence"], check=True, timeout=60, cwd=ROOT)
                        else:
                            backend = mode.split("-", 1)[1]
                            flight = fly(connection if backend == "pymavlink" else mavsdk_url, witness, path,
                                         "--backend", backend, *args.fly_args.split())
                        return_home(connection, HOME)
                        truth = witness_check(spec, flight.truth, reference) if flight.truth is not None else None
                        print(row(kind, mission, mode, flight, witness_check(spec, flight.track, reference), truth),
                              flush=True)
            finally:
                stop(kind, workdir)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
