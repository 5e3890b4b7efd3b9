"""``uavgso fly --mode auto`` on real PX4 and ArduPilot SITL: missions/flight/map1-3 fly to the end with exit 0,
and the track recorded independently on the second MAVLink link (TrackRecorder) never enters an obstacle
inflated by the safety margin and stays inside the corridor up to the goal; a corridor too small for the
vehicle ends in exit 7 after a confirmed hold.

One autopilot per kind for the whole module (several flights on it): each flight ends landed and disarmed
at home, where the next one starts. ArduPilot runs ``SPEEDUP`` times faster when the fixture says so
(``fly --speedup`` matches it). ``UAVGSO_SITL_RESULTS=FILE`` appends one JSON line per flight (the figures
docs/auto-flight.md quotes).
"""

from __future__ import annotations

import os

os.environ.setdefault("MAVLINK20", "1")

import json  # noqa: E402
import math  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from uavgso.cli.main import main  # noqa: E402
from uavgso.geometry import World  # noqa: E402
from uavgso.link.connection import Connection  # noqa: E402
from uavgso.link.recorder import TrackRecorder  # noqa: E402
from uavgso.offboard import modes  # noqa: E402
from uavgso.offboard.corridor import polyline_distance  # noqa: E402
from uavgso.spec import load_mission  # noqa: E402

pytestmark = pytest.mark.sitl

MISSIONS = Path(__file__).resolve().parents[2] / "missions" / "flight"
MAPS = ("map1", "map2", "map3")
#: PX4 SIH's position estimate wanders 0.6-0.9 m from its own setpoint (hover included; its simulated GPS):
#: as much as or more than the corridors the maps' gaps leave beside a 0.15 m safety margin (0.55 m in the
#: 1.5 m gaps of maps 1 and 3, 0.85 m in the 2.1 m gaps of map 2). Such a flight must then end in a confirmed
#: hold (exit 7) before the vehicle enters an inflated obstacle; it is reported as an expected failure.
PX4_WANDERS_OUT = {"map1": "1.5 m gaps", "map2": "2.1 m gaps", "map3": "1.5 m gaps"}
READY_TIMEOUT_S = 120.0
PREARM_CHECK = 0x10000000  # MAV_SYS_STATUS_PREARM_CHECK
EKF_POS_HORIZ_ABS, EKF_CONST_POS_MODE = 0x10, 0x80


def wait_ready(address: str, timeout_s: float = READY_TIMEOUT_S) -> None:
    """Until the vehicle would arm: its pre-arm checks pass (SYS_STATUS) and, on ArduPilot, the EKF has an
    absolute horizontal position (about 40 s after a fresh start)."""
    with Connection(address, heartbeat_timeout_s=30.0) as conn:
        ardupilot = conn.autopilot == "ardupilot"
        ekf_ok, good, asked = not ardupilot, 0, 0.0
        deadline = time.monotonic() + timeout_s
        with conn.subscribe("SYS_STATUS", "EKF_STATUS_REPORT") as sub:
            while time.monotonic() < deadline:
                if time.monotonic() - asked > 2.0:
                    conn.request_stream(1, 2.0)
                    conn.request_stream(193, 2.0)
                    asked = time.monotonic()
                msg = sub.get(0.5)
                if msg is None:
                    continue
                if msg.get_type() == "EKF_STATUS_REPORT":
                    ekf_ok = bool(msg.flags & EKF_POS_HORIZ_ABS) and not msg.flags & EKF_CONST_POS_MODE
                elif msg.onboard_control_sensors_health & PREARM_CHECK and ekf_ok:
                    good += 1
                    if good >= 2:
                        return
                else:
                    good = 0
    pytest.fail(f"the {address} vehicle was not ready to arm within {timeout_s:g} s")


def fly(sitl, mission: Path, capsys, *more: str) -> tuple[int, str, str]:
    speedup = getattr(sitl, "speedup", 1.0)
    # --max-lead-in-m: the vehicle starts where the previous flight's RTL landed it, about 1 m from home on PX4
    code = main(["fly", str(mission), "--mode", "auto", "--connection", sitl.gcs, "--speedup", f"{speedup:g}",
                 "--max-lead-in-m", "8", "--json", *more])
    out, err = capsys.readouterr()
    return code, out, err


def record(sitl, spec) -> TrackRecorder:
    return TrackRecorder(Connection(sitl.witness, heartbeat_timeout_s=30.0), spec.home, 10.0, height="ground").start()


def save(kind: str, name: str, report: dict, witness_max: float, witness_rms: float, wall_s: float) -> None:
    path = os.environ.get("UAVGSO_SITL_RESULTS")
    if path:
        row = {"autopilot": kind, "mission": name, "witness_deviation_max_m": round(witness_max, 3),
               "witness_deviation_rms_m": round(witness_rms, 3), "test_wall_s": round(wall_s, 1),
               **{k: report.get(k) for k in ("deviation_max_m", "deviation_rms_m", "duration_s", "wall_s",
                                             "corridor_m", "min_clearance_m", "track_points_in_obstacles",
                                             "items_passed", "items_total", "time_scale")}}
        with open(path, "a", encoding="utf-8") as f:
            f.write(json.dumps(row) + "\n")


def land_if_flying(sitl, timeout_s: float = 150.0) -> None:
    """Bring a held vehicle home (RTL) and on the ground for the next flight."""
    from uavgso.offboard.pymavlink_backend import PymavlinkBackend

    backend = PymavlinkBackend(Connection(sitl.gcs, heartbeat_timeout_s=10.0))
    backend.open()
    try:
        if backend.status().armed:
            backend.set_mode("rtl").wait(5.0)
            deadline = time.monotonic() + timeout_s
            while backend.status().armed and time.monotonic() < deadline:
                time.sleep(0.2)
    finally:
        backend.close()


def check_flight(sitl, name: str, capsys) -> None:
    mission = MISSIONS / f"{name}.yaml"
    spec = load_mission(mission)
    wait_ready(sitl.gcs)
    started = time.monotonic()
    recorder = record(sitl, spec)
    try:
        code, out, err = fly(sitl, mission, capsys)
    finally:
        track = recorder.stop()
        land_if_flying(sitl)
    world = World.from_spec(spec, margin=spec.safety_margin_m)
    if code == 7 and sitl.kind == "px4" and name in PX4_WANDERS_OUT and "the vehicle left the corridor" in err:
        report = json.loads(out)
        hold = modes.mode_for_role("px4", "brake").name
        assert "the vehicle left the corridor" in err and f"commanded to hold and is in {hold}" in err, err
        assert report["hold_confirmed"] and report["track_points_in_obstacles"] == 0, report
        flight = track.between(report["started_wall_s"], report["ended_wall_s"])
        assert not world.inside_inflated(flight.enu).any(), "the witness saw the vehicle in an inflated obstacle"
        save(sitl.kind, name, report, math.nan, math.nan, time.monotonic() - started)
        pytest.xfail(f"PX4 SIH left the {report['corridor_m']:g} m corridor ({PX4_WANDERS_OUT[name]}) and was held: "
                     f"{err.strip().splitlines()[-1]}")
    assert code == 0, err
    report = json.loads(out)
    assert report["outcome"] == "completed" and report["items_passed"] == report["items_total"], report
    assert report["landed"] if spec.mission.end in ("rtl", "land") else True
    corridor = report["corridor_m"]
    assert corridor == spec.corridor_m
    assert report["deviation_max_m"] <= corridor and report["track_points_in_obstacles"] == 0, report

    # the witness: the whole flight never inside an inflated obstacle, and inside the corridor to the goal
    flight = track.between(report["started_wall_s"], report["ended_wall_s"])
    assert len(flight) > 20, "the witness recorded almost nothing"
    inside = world.inside_inflated(flight.enu)
    assert not inside.any(), f"the witness saw the vehicle inside an inflated obstacle at {flight.enu[inside][0]}"
    to_goal = track.between(report["started_wall_s"], report["goal_wall_s"])
    off = polyline_distance(to_goal.enu, np.array(report["flight_path_enu"]))
    assert off.max() <= corridor, (f"the witness saw the vehicle {off.max():.2f} m from the flight path "
                                   f"(corridor {corridor:g} m)")
    save(sitl.kind, name, report, float(off.max()), float(np.sqrt(np.mean(off ** 2))), time.monotonic() - started)


def check_corridor_abort(sitl, capsys) -> None:
    mission = MISSIONS / "map1.yaml"
    wait_ready(sitl.gcs)
    try:
        code, out, err = fly(sitl, mission, capsys, "--corridor-m", "0.05")
    finally:
        mode_after = _mode(sitl)
        land_if_flying(sitl)
    assert code == 7, err
    line = [x for x in err.splitlines() if x.startswith("uavgso: error:")]
    assert len(line) == 1 and "Traceback" not in err, err
    hold = modes.mode_for_role(sitl.kind, "brake").name
    assert "from the planned path" in line[0] and "(bound 0.05 m)" in line[0], line[0]
    assert f"commanded to hold and is in {hold}" in line[0], line[0]
    report = json.loads(out)
    assert report["hold_confirmed"] and report["final_mode"] == hold, report
    assert modes.is_holding(sitl.kind, mode_after), mode_after  # still holding, seen on a fresh link


def _mode(sitl) -> str:
    with Connection(sitl.gcs, heartbeat_timeout_s=10.0) as conn:
        return modes.mode_from_heartbeat(sitl.kind, int(conn.vehicle_heartbeat.custom_mode))


@pytest.mark.parametrize("name", MAPS)
def test_px4_auto_flight_stays_in_the_corridor(px4_sitl, name, capsys):
    check_flight(px4_sitl, name, capsys)


def test_px4_corridor_too_small_ends_in_a_confirmed_hold(px4_sitl, capsys):
    check_corridor_abort(px4_sitl, capsys)


@pytest.mark.parametrize("name", MAPS)
def test_ardupilot_auto_flight_stays_in_the_corridor(ardupilot_sitl, name, capsys):
    check_flight(ardupilot_sitl, name, capsys)


def test_ardupilot_corridor_too_small_ends_in_a_confirmed_hold(ardupilot_sitl, capsys):
    check_corridor_abort(ardupilot_sitl, capsys)
