"""The simulated vehicle inside the fake autopilot, driven with plain MAVLink over UDP on 127.0.0.1.

Modes and their numbers in HEARTBEAT, arming and takeoff rules of each flavour, setpoint following,
PX4's offboard-loss failsafe, the speed-up factor, telemetry and origin, and a mission flown in AUTO.
"""

from __future__ import annotations

import os

os.environ.setdefault("MAVLINK20", "1")

import math  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from uavgso.link.connection import Connection  # noqa: E402
from uavgso.sim.vehicle import SimConfig, make_sim_autopilot  # noqa: E402
from uavgso.sim.testing import sample_mission  # noqa: E402
from uavgso.link.transfer import upload  # noqa: E402
from uavgso.sim.vehicle_state import DEFAULT_HOME  # noqa: E402
from uavgso.mission.items import GeoPoint, MavCmd, MissionType  # noqa: E402
from uavgso.autopilot import modes  # noqa: E402

NAN = math.nan


class Gcs:
    """A Connection plus blocking command helpers."""

    def __init__(self, conn: Connection) -> None:
        self.conn = conn

    def command(self, command: int, *params: float, timeout_s: float = 2.0) -> int | None:
        values = list(params) + [0.0] * (7 - len(params))
        with self.conn.subscribe("COMMAND_ACK") as acks:
            self.conn.send("command_long", target_system=1, target_component=1, command=command, confirmation=0,
                           **{f"param{i + 1}": float(v) for i, v in enumerate(values)})
            deadline = time.monotonic() + timeout_s
            while time.monotonic() < deadline:
                ack = acks.get(0.1)
                if ack is not None and ack.command == command:
                    return int(ack.result)
        return None

    def set_mode(self, autopilot: str, name: str, armed: bool = False) -> int | None:
        return self.command(176, *modes.flight_mode(autopilot, name).set_mode_params(armed))

    def setpoint(self, n: float, e: float, d: float, mask: int = 2496, vel=(0.0, 0.0, 0.0)) -> None:
        self.conn.send("set_position_target_local_ned", time_boot_ms=0, target_system=1, target_component=1,
                       coordinate_frame=1, type_mask=mask, x=n, y=e, z=d, vx=vel[0], vy=vel[1], vz=vel[2],
                       afx=0.0, afy=0.0, afz=0.0, yaw=0.0, yaw_rate=0.0)

    def wait_for(self, predicate, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if predicate():
                return True
            time.sleep(0.005)
        return predicate()


@pytest.fixture
def px4():
    fake, sim = make_sim_autopilot("px4", SimConfig(speedup=10.0))
    with fake, Connection(fake.gcs_address, heartbeat_timeout_s=5.0) as conn:
        yield sim, Gcs(conn)


@pytest.fixture
def ardupilot():
    fake, sim = make_sim_autopilot("ardupilot", SimConfig(speedup=10.0))
    with fake, Connection(fake.gcs_address, heartbeat_timeout_s=5.0) as conn:
        yield sim, Gcs(conn)


def last_heartbeat(gcs: Gcs, timeout_s: float = 1.5):
    with gcs.conn.subscribe("HEARTBEAT") as sub:
        return sub.get(timeout_s)


def test_px4_mode_numbers_and_armed_flag_in_the_heartbeat(px4):
    sim, gcs = px4
    assert gcs.set_mode("px4", "AUTO.MISSION") == 0
    hb = last_heartbeat(gcs)
    assert hb.custom_mode == (4 << 16) | (4 << 24) and hb.autopilot == 12
    assert hb.base_mode & 1 and not hb.base_mode & 128
    assert gcs.set_mode("px4", "AUTO.LOITER") == 0
    assert gcs.command(400, 1) == 0
    hb = last_heartbeat(gcs)
    assert hb.custom_mode == 50593792 and hb.base_mode & 128 and hb.system_status == 4
    assert gcs.command(176, 1, 9, 0) == 2  # no PX4 main mode 9: denied
    assert gcs.command(176, 0, 4, 3) == 3  # base mode without the custom flag: unsupported


def test_px4_offboard_needs_recent_setpoints_when_armed(px4):
    sim, gcs = px4
    assert gcs.command(400, 1) == 0
    assert gcs.set_mode("px4", "OFFBOARD", armed=True) == 2
    assert any("Offboard denied" in t for t in sim.statustexts)
    for _ in range(5):
        gcs.setpoint(0.0, 0.0, -2.0)
        time.sleep(0.005)
    assert gcs.set_mode("px4", "OFFBOARD", armed=True) == 0
    assert sim.mode == "OFFBOARD"


def test_px4_takes_off_from_offboard_follows_setpoints_then_fails_safe_into_hold(px4):
    sim, gcs = px4
    assert gcs.command(400, 1) == 0
    for _ in range(3):
        gcs.setpoint(3.0, -2.0, -4.0)
    assert gcs.set_mode("px4", "OFFBOARD", armed=True) == 0
    reached = gcs.wait_for(lambda: (gcs.setpoint(3.0, -2.0, -4.0) or True)
                           and math.dist(sim.position_ned, (3.0, -2.0, -4.0)) < 0.05
                           and math.hypot(*sim.velocity_ned) < 0.1, 5.0)  # there, not passing through
    assert reached and sim.mode == "OFFBOARD"
    stopped = sim.setpoints[-1].vehicle_s
    assert gcs.wait_for(lambda: sim.mode != "OFFBOARD", 2.0)
    change = sim.modes[-1]
    assert change.mode == "AUTO.LOITER" and change.reason == "offboard signal lost"
    assert 1.0 <= change.vehicle_s - stopped <= 1.2  # COM_OF_LOSS_T = 1 s of vehicle time
    assert math.dist(sim.position_ned, (3.0, -2.0, -4.0)) < 0.1  # holding where it was


def test_px4_takeoff_param7_is_amsl_and_ends_in_hold(px4):
    sim, gcs = px4
    assert gcs.command(22, *[NAN] * 6, DEFAULT_HOME.alt_m + 3.0) == 2  # disarmed: denied
    assert gcs.command(400, 1) == 0
    assert gcs.command(22, *[NAN] * 6, DEFAULT_HOME.alt_m + 3.0) == 0
    assert sim.mode == "AUTO.TAKEOFF"
    assert gcs.wait_for(lambda: sim.mode == "AUTO.LOITER", 5.0)
    assert sim.position_ned[2] == pytest.approx(-3.0, abs=0.06)
    assert gcs.command(22, *[NAN] * 7) == 0  # NaN: the MIS_TAKEOFF_ALT parameter (2.5 m)
    assert gcs.wait_for(lambda: sim.mode == "AUTO.LOITER" and abs(sim.position_ned[2] + 2.5) < 0.06, 5.0)


def test_ardupilot_arming_and_takeoff_rules(ardupilot):
    sim, gcs = ardupilot
    assert sim.mode == "STABILIZE"
    assert gcs.set_mode("ardupilot", "AUTO") == 0
    assert gcs.command(400, 1) == 4  # AUTO is not armable
    assert any("Mode not armable" in t for t in sim.statustexts)
    assert gcs.set_mode("ardupilot", "LOITER") == 0
    assert gcs.command(400, 1) == 0
    assert gcs.command(22, 0, 0, 0, 0, 0, 0, 2.0) == 4  # takeoff needs GUIDED
    assert gcs.set_mode("ardupilot", "GUIDED", armed=True) == 0
    gcs.setpoint(0.0, 0.0, -5.0)
    time.sleep(0.1)
    assert sim.landed  # setpoints alone do not lift an ArduPilot copter off
    assert gcs.command(22, 0, 0, 0, 0, 0, 0, 2.0) == 0  # param7: metres above home
    assert gcs.wait_for(lambda: abs(sim.position_ned[2] + 2.0) < 0.06 and abs(sim.velocity_ned[2]) < 0.1, 5.0)
    assert sim.mode == "GUIDED"
    hb = last_heartbeat(gcs)
    assert hb.custom_mode == 4 and hb.autopilot == 3 and hb.base_mode & 128
    # GUIDED keeps a position target without a stream (no failsafe), unlike PX4 OFFBOARD
    gcs.setpoint(2.0, 1.0, -3.0)
    assert gcs.wait_for(lambda: math.dist(sim.position_ned, (2.0, 1.0, -3.0)) < 0.05, 5.0)
    time.sleep(0.3)  # 3 s of vehicle time without a setpoint
    assert sim.mode == "GUIDED" and math.dist(sim.position_ned, (2.0, 1.0, -3.0)) < 0.05
    assert gcs.set_mode("ardupilot", "BRAKE", armed=True) == 0 and sim.mode == "BRAKE"


def test_velocity_only_setpoints_use_the_type_mask(px4):
    sim, gcs = px4
    assert gcs.command(400, 1) == 0
    gcs.setpoint(0.0, 0.0, -2.0)
    assert gcs.set_mode("px4", "OFFBOARD", armed=True) == 0
    assert gcs.wait_for(lambda: (gcs.setpoint(0.0, 0.0, -2.0) or True) and abs(sim.position_ned[2] + 2.0) < 0.05, 5.0)
    start = sim.position_ned
    mask_velocity_only = 0b0000_1001_1100_0111  # 2503: position and acceleration ignored
    # the position fields say "go to 50, 50" but are masked out: only the velocity (1 m/s north) counts
    t0 = sim.now_s()
    while sim.now_s() - t0 < 2.0:
        gcs.setpoint(50.0, 50.0, -2.0, mask=mask_velocity_only, vel=(1.0, 0.0, 0.0))
        time.sleep(0.01)
    moved = np.subtract(sim.position_ned, start)
    assert moved[0] == pytest.approx(2.0, abs=0.4) and abs(moved[1]) < 0.05


def test_speedup_scales_the_vehicle_clock_and_telemetry_is_consistent():
    origin = GeoPoint(47.3970, 8.5450, 480.0)
    fake, sim = make_sim_autopilot("px4", SimConfig(speedup=4.0, origin=origin))
    with fake, Connection(fake.gcs_address, heartbeat_timeout_s=5.0) as conn:
        with conn.subscribe("LOCAL_POSITION_NED", "GLOBAL_POSITION_INT", "GPS_GLOBAL_ORIGIN") as sub:
            gcs = Gcs(conn)
            assert gcs.command(512, 49) == 0
            got: dict[str, list] = {"LOCAL_POSITION_NED": [], "GLOBAL_POSITION_INT": [], "GPS_GLOBAL_ORIGIN": []}
            deadline = time.monotonic() + 0.6
            while time.monotonic() < deadline:
                msg = sub.get(0.05)
                if msg is not None:
                    got[msg.get_type()].append((time.monotonic(), msg))
    local = got["LOCAL_POSITION_NED"]
    (w0, m0), (w1, m1) = local[0], local[-1]
    assert (m1.time_boot_ms - m0.time_boot_ms) / 1000.0 / (w1 - w0) == pytest.approx(4.0, rel=0.1)
    assert 10 <= len(local) <= 25  # ~30 Hz of wall time
    o = got["GPS_GLOBAL_ORIGIN"][0][1]
    assert (o.latitude, o.longitude, o.altitude) == (473970000, 85450000, 480000)
    # the vehicle stands at home, which lies north-east of and 8 m above the origin
    g = got["GLOBAL_POSITION_INT"][-1][1]
    assert (g.lat, g.lon) == (round(DEFAULT_HOME.lat_deg * 1e7), round(DEFAULT_HOME.lon_deg * 1e7))
    assert g.alt == pytest.approx(DEFAULT_HOME.alt_m * 1000, abs=2) and abs(g.relative_alt) <= 2
    n, e, d = m1.x, m1.y, m1.z
    assert n > 70 and e > 40 and d == pytest.approx(-8.0, abs=1e-3)


def test_parameters_answer_param_set_and_read(px4):
    sim, gcs = px4
    with gcs.conn.subscribe("PARAM_VALUE") as sub:
        gcs.conn.send("param_set", target_system=1, target_component=1, param_id=b"MIS_TAKEOFF_ALT", param_value=4.0,
                      param_type=9)
        msg = sub.get(1.0)
    assert msg.param_id == "MIS_TAKEOFF_ALT" and msg.param_value == 4.0
    assert sim.params["MIS_TAKEOFF_ALT"] == 4.0


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_mission_in_auto_reports_items_reached_within_their_acceptance_radius(flavour):
    fake, sim = make_sim_autopilot(flavour, SimConfig(speedup=20.0))
    mission = sample_mission(6, flavour)  # takeoff 10 m, waypoints (r = 2 m), a speed change, RTL
    with fake, Connection(fake.gcs_address, heartbeat_timeout_s=5.0) as conn:
        gcs = Gcs(conn)
        upload(conn, mission, MissionType.MISSION)
        with conn.subscribe("MISSION_ITEM_REACHED", "MISSION_CURRENT") as sub:
            if flavour == "px4":
                assert gcs.set_mode("px4", "AUTO.MISSION") == 0
                assert gcs.command(400, 1) == 0
            else:
                assert gcs.set_mode("ardupilot", "GUIDED") == 0
                assert gcs.command(400, 1) == 0
                assert gcs.set_mode("ardupilot", "AUTO", armed=True) == 0
                time.sleep(0.1)
                assert sim.landed  # ArduPilot waits for MISSION_START on the ground
                assert gcs.command(300, 0, 0) == 0
            reached, currents, where = [], [], {}
            deadline = time.monotonic() + 20.0
            while time.monotonic() < deadline and sim.armed or not reached:
                msg = sub.get(0.05)
                if msg is None:
                    if time.monotonic() > deadline:
                        break
                    continue
                if msg.get_type() == "MISSION_ITEM_REACHED":
                    reached.append(msg.seq)
                    where[msg.seq] = sim.position_ned
                else:
                    currents.append(msg.seq)
    first = 1 if flavour == "ardupilot" else 0  # ArduPilot's seq 0 is home, never flown
    flown = [item for item in mission[first:] if item.command in (MavCmd.NAV_TAKEOFF, MavCmd.NAV_WAYPOINT)]
    assert reached[:len(flown)] == [item.seq for item in flown]
    for item in flown[1:]:
        target = sim.geodetic_to_ned(item.x / 1e7, item.y / 1e7, sim.state.home.alt_m + item.z)
        assert math.dist(where[item.seq], target) <= item.param2 + 0.3  # reached inside its acceptance radius
    assert set(currents) >= {item.seq for item in flown[1:]}  # each advance is announced
    assert currents == sorted(currents)
    assert not sim.armed and sim.landed  # RTL: back home, landed and disarmed
    home = sim.geodetic_to_ned(sim.state.home.lat_deg, sim.state.home.lon_deg, sim.state.home.alt_m)
    assert math.dist(sim.position_ned[:2], home[:2]) < 0.5
