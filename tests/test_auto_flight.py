"""``uavgso fly --mode auto`` without SITL: the flight path from where the vehicle stands, the flight-oriented
compiled mission, progress from MISSION_CURRENT, and whole AUTO flights against the simulated vehicle (on
127.0.0.1, 5x faster than real time), including the corridor abort that holds the vehicle.
"""

from __future__ import annotations

import os

os.environ.setdefault("MAVLINK20", "1")

import json  # noqa: E402
import math  # noqa: E402
import threading  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from uavgso.cli.main import main  # noqa: E402
from uavgso.errors import FlightError  # noqa: E402
from uavgso.geometry import World  # noqa: E402
from uavgso.sim.fake_autopilot import FakeAutopilot  # noqa: E402
from uavgso.sim.vehicle import SimConfig, SimVehicle  # noqa: E402
from uavgso.mission.compiler import compile_flight_plan, compile_plan  # noqa: E402
from uavgso.mission.items import GeoPoint, MavCmd, MavFrame  # noqa: E402
from uavgso.autopilot.navigation import navigation_for  # noqa: E402
from uavgso.autopilot.profiles import profile_for  # noqa: E402
from uavgso.offboard.auto_flight import check_end, flight_path  # noqa: E402
from uavgso.offboard.corridor import polyline_distance  # noqa: E402
from uavgso.offboard.mission_flight import _Progress  # noqa: E402
from uavgso.mission_file import load_mission  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
MISSIONS = ROOT / "missions"
MAP1_WPS = np.array([[0.0, -4.0, 1.0], [3.75, 1.25, 1.0], [3.75, 1.25, 3.0], [3.75, 14.25, 3.0],
                     [2.0, 14.25, 4.25], [2.0, 17.0, 4.25], [2.0, 17.0, 3.0]])
SPEEDUP = "5"


@pytest.fixture(scope="module")
def map1_flight():
    return load_mission(MISSIONS / "flight" / "map1.yaml")


# ------------------------------------------------------------------------------------------- flight path

def test_vehicle_at_home_takes_off_and_flies_a_straight_lead_in_to_the_start(map1_flight):
    path = flight_path(map1_flight, MAP1_WPS, [0.0, 0.0, -0.2])
    assert np.allclose(path.points[:3], [[0, 0, 0], [0, 0, 1.0], [0, -4, 1.0]])
    assert np.allclose(path.points[2:], MAP1_WPS) and path.start_index == 2
    assert "straight lead-in of 4.00 m" in path.lead_in


def test_vehicle_below_the_start_takes_off_straight_to_it(map1_flight):
    path = flight_path(map1_flight, MAP1_WPS, [0.0, -4.0, 0.0])
    assert np.allclose(path.points[0], [0, -4, 0]) and np.allclose(path.points[1:], MAP1_WPS)
    assert path.lead_in == "takeoff straight to the start"


def test_a_wall_between_vehicle_and_start_gets_a_lead_in_planned_on_the_grid():
    spec = load_mission(MISSIONS / "flight" / "map3.yaml")
    wps = np.array([[0.0, -4.0, 1.0], [0.0, -4.0, 2.25], [0.0, 1.25, 2.25]])
    path = flight_path(spec, wps, [0.0, 0.0, 0.0])
    assert "planned on the grid" in path.lead_in
    world = World.from_spec(spec)  # the planning margin: safety margin + corridor
    lead = path.points[1:path.start_index + 1]
    assert np.allclose(lead[0], [0, 0, 1.0]) and np.allclose(lead[-1], [0, -4, 1.0])
    assert world.path_free(lead)
    # the straight way would cross the wall at y = -2..-1.5 (z 0..1.5)
    assert not world.segments_free(np.array([[0.0, 0.0, 1.0]]), np.array([[0.0, -4.0, 1.0]]))[0]


def test_a_vehicle_inside_an_inflated_obstacle_or_far_away_is_refused():
    paper_home_map2 = load_mission(MISSIONS / "map2.yaml").model_copy(
        update={"safety_margin_m": 0.25})  # the paper's home: 0.1 m from the first wall
    wps = np.array([[0.0, 1.0, 5.0], [2.25, 1.0, 5.0]])
    with pytest.raises(FlightError, match="inside an obstacle inflated"):
        flight_path(paper_home_map2, wps, [0.0, 0.0, 0.0])
    flight_map2 = load_mission(MISSIONS / "flight" / "map2.yaml")
    path = flight_path(flight_map2, wps, [-1.5, 1.0, 0.0])  # where PX4 SIH's default home lies in it
    assert np.allclose(path.points[:3], [[-1.5, 1, 0], [-1.5, 1, 5], [0, 1, 5]])
    with pytest.raises(FlightError, match="from the plan's start"):
        flight_path(flight_map2, wps, [40.0, 1.0, 0.0])


def test_the_end_must_be_clear(map1_flight):
    path = flight_path(map1_flight, MAP1_WPS, [0.0, 0.0, 0.0])
    world = World.from_spec(map1_flight, margin=map1_flight.safety_margin_m)
    check_end(map1_flight, path, world)  # RTL: straight up from the goal, down to home
    under = map1_flight.model_copy(update={"goal": (2.0, 19.0, 3.0)})  # below the box at y 18..19, z 4.5..6
    moved = type(path)(np.vstack([path.points[:-1], [[2.0, 18.5, 3.0]]]), path.start_index, path.lead_in)
    with pytest.raises(FlightError, match="RTL climb"):
        check_end(under, moved, world)


# ------------------------------------------------------------------------------------------- compiled form

@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_flight_mission_takes_off_where_the_vehicle_stands_and_stops_at_every_corner(map1_flight, autopilot):
    path = flight_path(map1_flight, MAP1_WPS, [0.3, 0.2, 0.0])
    plan = compile_flight_plan(path.points, map1_flight, autopilot, ground_amsl_m=488.4)
    nav = navigation_for(autopilot)
    items = list(plan.mission[1:] if autopilot == "ardupilot" else plan.mission)
    takeoff, speed, *waypoints, end = items
    assert takeoff.command == MavCmd.NAV_TAKEOFF and takeoff.current == 1
    assert speed.command == MavCmd.DO_CHANGE_SPEED and speed.param2 == map1_flight.vehicle.cruise_speed_m_s
    extra = plan.metadata["approach_stops"]
    assert [w.command for w in waypoints] == [MavCmd.NAV_WAYPOINT] * (len(path.points) - 1 + extra)
    legs = np.linalg.norm(np.diff(path.points[1:], axis=0), axis=1)
    assert extra == (int((legs > 1.5).sum()) if autopilot == "px4" else 0)  # PX4: a stop 1 m short of corners
    assert end.command == MavCmd.NAV_RETURN_TO_LAUNCH
    assert all(w.param1 >= 1.0 for w in waypoints)  # a stop at every corner (the takeoff point included)
    lat0, lon0 = waypoints[0].x, waypoints[0].y
    assert (takeoff.x, takeoff.y) == (lat0, lon0)  # the takeoff point is straight above the launch point
    if autopilot == "px4":
        from uavgso.geo import geodetic_to_enu

        enu = geodetic_to_enu(np.array([w.x for w in waypoints]) / 1e7, np.array([w.y for w in waypoints]) / 1e7,
                              np.array([w.z for w in waypoints]) - 488.4, map1_flight.home)
        enu[:, 2] = np.array([w.z for w in waypoints]) - 488.4
        assert polyline_distance(enu, path.points).max() < 0.02  # the extra stops lie on the legs
        assert all(w.frame == MavFrame.GLOBAL_INT for w in [takeoff, *waypoints])  # AMSL: PX4 moves its home
        assert takeoff.z == pytest.approx(488.4 + 1.0) and waypoints[-1].z == pytest.approx(488.4 + 3.0)
        assert all(w.param2 == nav.acceptance_m and w.param4 == 0.0 for w in waypoints)  # radius, fixed yaw
    else:  # ArduPilot's native form (plain frames, no NaN, altitudes it stores to the centimetre)
        assert all(w.frame == MavFrame.GLOBAL_RELATIVE_ALT for w in [takeoff, *waypoints])
        assert all(w.param1 == 1.0 for w in waypoints)
        assert not any(math.isnan(v) for it in items for v in (it.param1, it.param2, it.param3, it.param4))
        stored = [profile_for("ardupilot").stored(it) for it in items]
        assert stored[0].z == pytest.approx(1.0) and stored[-2].z == pytest.approx(3.0)
        assert all(round(it.z, 2) == pytest.approx(it.z, abs=1e-6) for it in stored)
    fence = np.array([[f.x, f.y] for f in plan.fence]) / 1e7
    launch = np.array([takeoff.x, takeoff.y]) / 1e7
    assert (fence.min(axis=0) < launch).all() and (launch < fence.max(axis=0)).all()


def test_flight_speed_is_capped_by_the_cruise_speed_and_export_is_unchanged(map1_flight):
    path = flight_path(map1_flight, MAP1_WPS, [0.0, 0.0, 0.0])
    plan = compile_flight_plan(path.points, map1_flight, "px4", speed_m_s=9.0, ground_amsl_m=488.0)
    assert plan.mission[1].param2 == map1_flight.vehicle.cruise_speed_m_s
    exported = compile_plan(MAP1_WPS, map1_flight)  # export/upload keep their form
    assert exported.mission[2].param1 == 0.0 and exported.mission[2].frame == MavFrame.GLOBAL_RELATIVE_ALT_INT


def test_progress_counts_an_item_whose_reached_was_skipped():
    progress = _Progress([0, 2, 3, 4])
    progress.on_reached(0)
    progress.on_current(2)
    progress.on_reached(3)  # PX4 can skip the REACHED of 2 when 3 follows in the same cycle
    assert progress.passed_list() == [0, 2, 3] and not progress.passed(4)
    progress.on_current(5)  # the goal's REACHED skipped, the RTL item current
    assert progress.passed(4)


# ------------------------------------------------------------------------------------------- flights

def sim_at_home(spec, autopilot: str, **config):
    home = GeoPoint(spec.home.lat_deg, spec.home.lon_deg, spec.home.alt_amsl_m)
    fake = FakeAutopilot(autopilot, home=home, address="udpin:127.0.0.1:0")
    sim = SimVehicle(fake, SimConfig(speedup=float(SPEEDUP), **config))
    return fake, sim


def fly_auto(fake, mission: Path, *more: str) -> list[str]:
    return ["fly", str(mission), "--mode", "auto", "--connection", fake.gcs_address, "--speedup", SPEEDUP, *more]


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_auto_flight_from_home_flies_to_the_goal_and_returns(capsys, autopilot):
    mission = MISSIONS / "map1.yaml"  # the paper's map, corridor = safety margin 0 -> use a bound
    spec = load_mission(mission)
    fake, sim = sim_at_home(spec, autopilot)
    with fake:
        code = main(fly_auto(fake, mission, "--corridor-m", "0.3", "--json"))
    out, err = capsys.readouterr()
    assert code == 0, err
    report = json.loads(out)
    assert report["mode"] == "auto" and report["autopilot"] == autopilot and report["outcome"] == "completed"
    assert report["items_passed"] == report["items_total"] and report["landed"]
    assert report["max_deviation_m"] < 0.3 and report["track_points_in_obstacles"] == 0
    assert report["lead_in"].startswith("takeoff to 1.00 m, straight lead-in")
    assert "read back identical" in err and "fly: armed" in err
    path = np.array(report["flight_path_enu"])
    assert np.allclose(path[0][:2], [0, 0], atol=0.05)
    # the simulated vehicle flew the straight legs
    flown = sim.position_ned
    assert sim.landed and math.dist(flown[:2], (0.0, 0.0)) < 0.5  # back at home after the RTL


def test_auto_flight_report_lines(capsys):
    mission = MISSIONS / "map1.yaml"
    spec = load_mission(mission)
    fake, _sim = sim_at_home(spec, "px4")
    with fake:
        code = main(fly_auto(fake, mission, "--corridor-m", "0.3"))
    out, err = capsys.readouterr()
    assert code == 0, err
    assert out.startswith("auto flight (px4): completed;")
    assert "deviation from the flight path: max" in out and "(corridor 0.3 m)" in out
    assert "points inside obstacles inflated by 0 m" in out and "landed and disarmed" in out


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_leaving_the_corridor_commands_hold_and_exits_7(capsys, autopilot):
    mission = MISSIONS / "map1.yaml"
    spec = load_mission(mission)
    fake, sim = sim_at_home(spec, autopilot, position_gain=0.3)  # a sloppy vehicle: corners overshoot
    with fake:
        code = main(fly_auto(fake, mission, "--corridor-m", "0.02", "--json"))
        time.sleep(0.1)
        mode, armed = sim.mode, sim.armed
    out, err = capsys.readouterr()
    assert code == 7, err
    line = [x for x in err.splitlines() if x.startswith("uavgso: error:")]
    assert len(line) == 1 and "Traceback" not in err, err
    hold = "AUTO.LOITER" if autopilot == "px4" else "BRAKE"
    assert "the vehicle left the corridor:" in line[0] and "(bound 0.02 m)" in line[0]
    assert f"the vehicle was commanded to hold and is in {hold}" in line[0]
    assert mode == hold and armed  # held in the air, not landed or left in AUTO
    report = json.loads(out)
    assert report["hold_confirmed"] and report["outcome"].startswith("the vehicle left the corridor")


def test_a_vehicle_that_leaves_auto_by_itself_ends_the_flight(capsys):
    mission = MISSIONS / "map1.yaml"
    spec = load_mission(mission)
    fake, sim = sim_at_home(spec, "px4")
    done = threading.Event()

    def take_over() -> None:  # a pilot switches to Position mode mid-mission
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and not done.is_set():
            if sim.mode == "AUTO.MISSION" and sim.position_ned[2] < -0.8:
                sim.set_mode("POSCTL", "pilot")
                return
            time.sleep(0.005)

    with fake:
        watcher = threading.Thread(target=take_over, daemon=True)
        watcher.start()
        try:
            code = main(fly_auto(fake, mission, "--corridor-m", "0.5"))
        finally:
            done.set()
        mode = sim.mode
    _out, err = capsys.readouterr()
    assert code == 7, err
    assert "left the mission by itself (now POSCTL)" in err and mode == "POSCTL"


def test_auto_mode_usage_errors(capsys):
    mission = MISSIONS / "map1.yaml"
    assert main(["fly", str(mission), "--mode", "auto", "--connection", "udpout:127.0.0.1:9", "--backend",
                 "mavsdk"]) == 2
    assert "pymavlink backend only" in capsys.readouterr().err
    assert main(["fly", str(mission), "--mode", "auto", "--connection", "udpout:127.0.0.1:9"]) == 2
    assert "corridor" in capsys.readouterr().err  # map1's safety margin is 0: no corridor to watch
