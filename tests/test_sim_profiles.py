"""The realistic profiles of the simulated vehicle over MAVLink on 127.0.0.1: a PX4-like vehicle that does
not flatter (its reported position wanders and lags, its truth strays further), the CLI options, and
Map 1 flown offboard by the project's ground station on the PX4-like and the ArduPilot-like vehicle.

A PX4 SIH flight goes through walls when the ground station does not watch it; on the PX4-like vehicle
the flight must therefore either stay inside the corridor or be held with exit 7 - never "completed"
with an unsafe track. The ArduPilot-like vehicle tracks within centimetres to a decimetre and completes.
"""

from __future__ import annotations

import os

os.environ.setdefault("MAVLINK20", "1")

import math  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from uavgso.cli.main import main  # noqa: E402
from uavgso.errors import FlightError  # noqa: E402
from uavgso.link.connection import Connection  # noqa: E402
from uavgso.sim.fake_autopilot import FakeAutopilot  # noqa: E402
from uavgso.sim.vehicle import SimConfig, SimVehicle, make_sim_autopilot, spawn_below_start  # noqa: E402
from uavgso.mission.items import GeoPoint  # noqa: E402
from uavgso.autopilot import modes  # noqa: E402
from uavgso.offboard.flight import FlightOptions, OffboardFlight, stream_options  # noqa: E402
from uavgso.offboard.pymavlink_backend import PymavlinkBackend  # noqa: E402
from uavgso.offboard.streamer import OffboardAborted  # noqa: E402
from uavgso.offboard.testing import OFFSET_ORIGIN  # noqa: E402
from uavgso.pipeline import run_pipeline  # noqa: E402

SPEEDUP = 5.0
POSITION_ONLY = 0b0000_1001_1111_1000


def command(conn: Connection, cmd: int, *params: float, timeout_s: float = 2.0) -> int | None:
    values = list(params) + [0.0] * (7 - len(params))
    with conn.subscribe("COMMAND_ACK") as acks:
        conn.send("command_long", target_system=1, target_component=1, command=cmd, confirmation=0,
                  **{f"param{i + 1}": float(v) for i, v in enumerate(values)})
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            ack = acks.get(0.1)
            if ack is not None and ack.command == cmd:
                return int(ack.result)
    return None


def test_px4_sih_hovers_like_px4_sih_over_mavlink():
    """Held at a fixed setpoint 3 m up, the reported position wanders tenths of a metre (not centimetres),
    slowly; the truth is elsewhere again; the vehicle publishes PX4's limits as parameters."""
    fake, sim = make_sim_autopilot("px4", SimConfig.profile("px4-sih", speedup=10.0, seed=3))
    target = (0.0, 0.0, -3.0)
    with fake, Connection(fake.gcs_address, heartbeat_timeout_s=5.0) as conn:

        def setpoint() -> None:
            conn.send("set_position_target_local_ned", time_boot_ms=0, target_system=1, target_component=1,
                      coordinate_frame=1, type_mask=POSITION_ONLY, x=target[0], y=target[1], z=target[2],
                      vx=0.0, vy=0.0, vz=0.0, afx=0.0, afy=0.0, afz=0.0, yaw=0.0, yaw_rate=0.0)

        def stream(vehicle_s: float) -> None:
            until = sim.now_s() + vehicle_s
            while sim.now_s() < until:
                setpoint()
                time.sleep(0.005)

        assert command(conn, 400, 1) == 0
        stream(1.5)
        assert command(conn, 176, *modes.flight_mode("px4", "OFFBOARD").set_mode_params(True)) == 0
        stream(20.0)  # take off and let the drift build up
        with conn.subscribe("LOCAL_POSITION_NED") as positions:
            reported, truth, stamps = [], [], []
            until = sim.now_s() + 15.0
            while sim.now_s() < until:
                setpoint()
                msg = positions.get(0.005)
                if msg is not None:
                    reported.append((msg.x, msg.y, msg.z))
                    truth.append(sim.true_position_ned)
                    stamps.append(msg.time_boot_ms / 1000.0)
        with conn.subscribe("PARAM_VALUE") as values:
            conn.send("param_request_read", target_system=1, target_component=1, param_id=b"MPC_XY_VEL_MAX",
                      param_index=-1)
            value = values.get(2.0)
    assert sim.mode == "OFFBOARD"
    wander = np.linalg.norm(np.array(reported) - target, axis=1)
    assert 0.1 < wander.max() < 1.5, wander.max()  # the ideal vehicle: below a centimetre
    # it drifts, it does not jump (per vehicle second: a loaded test machine can miss samples in between)
    rate = np.abs(np.diff(wander)) / np.maximum(np.diff(stamps), 1.0 / 30.0)
    assert rate.max() < 1.0, rate.max()  # 0.16 m/s typically; a 0.1 m jump in one sample is 3 m/s
    off_truth = np.linalg.norm(np.array(reported) - np.array(truth), axis=1)
    assert off_truth.max() > 0.05  # the estimate is not the truth
    assert value is not None and value.param_value == 12.0


def test_fake_autopilot_sim_profile_option(capsys):
    assert main(["fake-autopilot", "--connection", "udpin:127.0.0.1:0", "--sim", "--duration-s", "0.2"]) == 0
    assert "simulated px4 vehicle (speed-up 1x), profile px4-sih" in capsys.readouterr()[1]
    assert main(["fake-autopilot", "--connection", "udpin:127.0.0.1:0", "--sim", "--autopilot", "ardupilot",
                 "--duration-s", "0.2"]) == 0
    assert "profile ardupilot-sitl" in capsys.readouterr()[1]
    assert main(["fake-autopilot", "--connection", "udpin:127.0.0.1:0", "--sim", "--sim-profile", "ideal",
                 "--duration-s", "0.2"]) == 0
    assert "profile ideal" in capsys.readouterr()[1]
    assert main(["fake-autopilot", "--connection", "udpin:127.0.0.1:0", "--sim-profile", "ideal"]) == 2
    assert "need --sim" in capsys.readouterr()[1]


# ------------------------------------------------------------------------------------------- Map 1 offboard

@pytest.fixture(scope="module")
def planned(map1_flight):
    return run_pipeline(map1_flight)


def fly_map1(spec, planned, profile: str, seed: int):
    """Map 1 offboard as ``uavgso fly --arm`` flies it (pymavlink, acceleration feed-forward, the tracking
    correction, the corridor watch): (report or None, the FlightError or None, the flight, the sim)."""
    autopilot = "ardupilot" if profile.startswith("ardupilot") else "px4"
    fake = FakeAutopilot(autopilot, home=GeoPoint(spec.home.lat_deg, spec.home.lon_deg, spec.home.alt_amsl_m))
    sim = SimVehicle(fake, SimConfig.profile(profile, speedup=SPEEDUP, spawn=spawn_below_start(spec),
                                             origin=OFFSET_ORIGIN, seed=seed))
    report = error = None
    with fake:
        backend = PymavlinkBackend(Connection(fake.gcs_address, heartbeat_timeout_s=5.0), acceleration=True)
        backend.open()
        try:
            options = FlightOptions(stream=stream_options(20.0, SPEEDUP, acceptance_radius_m=0.5), arm=True)
            flight = OffboardFlight(backend, spec, planned.problem.world, planned.trajectory, options,
                                    on_stage=lambda _text: None)
            try:
                report = flight.run()
            except FlightError as exc:
                error = exc
        finally:
            backend.close()
        time.sleep(0.05)
    return report, error, flight, sim


def test_px4_like_vehicle_on_map1_is_held_or_safe_never_flattered(map1_flight, planned):
    report, error, flight, sim = fly_map1(map1_flight, planned, "px4-sih", seed=0)
    if error is None:  # completed: then the flown track was safe
        assert report.outcome == "completed" and report.track_points_in_obstacles == 0
        deviation = flight.corridor.deviation(report.flown_enu)
        assert deviation.max() <= flight.corridor.bound_m
    else:  # held: exit 7, hold commanded and confirmed, the reason in one line
        assert error.exit_code == 7 and "\n" not in str(error)
        if isinstance(error, OffboardAborted):
            assert "left the corridor" in str(error) or "entered an obstacle" in str(error)
            assert error.log.hold_confirmed and modes.is_holding("px4", sim.mode)
            deviation = flight.corridor.deviation(flight.report(error.log).flown_enu)
        else:
            assert "takeoff height" in str(error)  # its height estimate wandered too far near the ground
            deviation = np.array([math.inf])
    assert deviation.max() > 0.3  # the ideal vehicle strays 0.05 m: this one does not flatter


def test_ardupilot_like_vehicle_flies_map1_within_a_decimetre_or_so(map1_flight, planned):
    report, error, flight, sim = fly_map1(map1_flight, planned, "ardupilot-sitl", seed=0)
    assert error is None, error
    assert report.outcome == "completed" and report.reached_goal and report.track_points_in_obstacles == 0
    deviation = flight.corridor.deviation(report.flown_enu)
    assert 0.02 < deviation.max() < 0.3  # ArduPilot SITL: 0.13 m; the ideal vehicle: below 0.05 m
    assert modes.is_holding("ardupilot", sim.mode)
