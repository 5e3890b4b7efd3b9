"""Offboard flights of Map 1 against the simulated vehicle over UDP on 127.0.0.1, with both backends.

The vehicle's clock runs 5x faster than the wall clock (SimConfig.speedup) and the streamer follows it
(StreamOptions.time_scale). The vehicle's local origin is put away from the plan's home, so a flight
only lands on the goal if the ENU -> local NED mapping is right. Everything about timing is checked on
the vehicle's side, from the arrival times it recorded (in vehicle seconds).
"""

from __future__ import annotations

import os

os.environ.setdefault("MAVLINK20", "1")

import threading  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from uavgso.errors import FlightError  # noqa: E402
from uavgso.link.connection import Connection  # noqa: E402
from uavgso.sim.faults import FaultConfig  # noqa: E402
from uavgso.autopilot import modes  # noqa: E402
from uavgso.offboard.correction import CorrectionOptions  # noqa: E402
from uavgso.offboard.flight import FlightOptions, OffboardFlight, stream_options  # noqa: E402
from uavgso.offboard.mavsdk_backend import MavsdkBackend  # noqa: E402
from uavgso.offboard.pymavlink_backend import MASK_POS_VEL_YAW, PymavlinkBackend  # noqa: E402
from uavgso.offboard.streamer import OffboardAborted  # noqa: E402
from uavgso.mission.items import GeoPoint  # noqa: E402
from uavgso.offboard.testing import OFFSET_ORIGIN, distinct, received_enu, sim_at_start, sim_frame  # noqa: E402
from uavgso.pipeline import run_pipeline  # noqa: E402

SPEEDUP = 5.0
RATE_HZ = 20.0


@pytest.fixture(scope="module")
def planned(map1_flight):
    return run_pipeline(map1_flight)


def make_backend(kind: str, fake):
    if kind == "mavsdk":
        return MavsdkBackend(f"udpout://127.0.0.1:{fake.port}", connect_timeout_s=5.0)
    return PymavlinkBackend(Connection(fake.gcs_address, heartbeat_timeout_s=5.0))


def options(**more) -> FlightOptions:
    """Position + velocity setpoints exactly as sampled (no tracking correction), so the stream can be
    compared sample by sample with the trajectory."""
    stream = stream_options(RATE_HZ, SPEEDUP, acceptance_radius_m=0.5, correction=CorrectionOptions(gain_per_s=0.0),
                            **more)
    return FlightOptions(stream=stream, arm=True, acceleration=False)


class Flown:
    """One completed flight and what the vehicle recorded."""

    def __init__(self, spec, planned, backend_kind: str, autopilot: str) -> None:
        fake, sim = sim_at_start(spec, autopilot, speedup=SPEEDUP)
        started = time.monotonic()
        with fake:
            backend = make_backend(backend_kind, fake)
            backend.open()
            try:
                self.autopilot_seen = backend.autopilot
                self.flight = OffboardFlight(backend, spec, planned.problem.world, planned.trajectory, options())
                self.report = self.flight.run()
            finally:
                backend.close()
            time.sleep(0.05)
        self.wall_s = time.monotonic() - started
        self.sim = sim
        self.setpoints = list(sim.setpoints)
        self.frame = sim_frame(spec, sim)


@pytest.fixture(scope="module", params=[("pymavlink", "px4"), ("mavsdk", "px4"), ("pymavlink", "ardupilot")],
                ids=lambda p: f"{p[0]}-{p[1]}")
def flown(request, map1_flight, planned) -> Flown:
    kind, autopilot = request.param
    return Flown(map1_flight, planned, kind, autopilot)


def offboard_command_time(flown: Flown) -> float:
    """Vehicle time of the first accepted DO_SET_MODE into OFFBOARD/GUIDED that the streamer sent."""
    autopilot = flown.sim.autopilot
    target = modes.mode_for_role(autopilot, "offboard")
    for c in flown.sim.commands:
        if c.command == 176 and int(c.params[1]) == target.param2 and c.result == 0 and \
                any(s.vehicle_s < c.vehicle_s for s in flown.setpoints):
            return c.vehicle_s
    raise AssertionError("no offboard mode command after a setpoint")


def test_discovery_and_backend_autopilot(flown):
    assert flown.autopilot_seen == flown.sim.autopilot
    assert flown.report.outcome == "completed"


def test_stream_runs_at_least_one_second_before_the_mode_switch(flown):
    first = flown.setpoints[0].vehicle_s
    switch = offboard_command_time(flown)
    assert switch - first >= 1.0
    before = [s for s in flown.setpoints if s.vehicle_s < switch]
    assert len(before) >= RATE_HZ  # a steady stream, not one early setpoint


def test_stream_rate_is_the_requested_one_in_vehicle_time(flown):
    switch = offboard_command_time(flown)
    moving = [s for s in distinct(flown.setpoints) if s.vehicle_s > switch + 1.0]
    intervals = np.diff([s.vehicle_s for s in moving])
    assert len(intervals) > 200
    assert np.median(intervals) == pytest.approx(1.0 / RATE_HZ, rel=0.1)
    assert len(moving) / (moving[-1].vehicle_s - moving[0].vehicle_s) == pytest.approx(RATE_HZ, rel=0.1)
    assert np.percentile(intervals, 99) < 3.0 / RATE_HZ  # no gaps near PX4's 1 s offboard-loss limit
    assert flown.report.skipped_ticks <= 0.03 * flown.report.setpoints_sent  # rare, and reported


def test_every_setpoint_is_in_free_space_and_uses_the_pos_vel_mask(flown, planned):
    world = planned.problem.world
    enu, _ = received_enu(flown.setpoints, flown.frame)
    for solid in world.inflated:
        assert not solid.contains(enu).any()
    assert {s.type_mask for s in flown.setpoints} == {MASK_POS_VEL_YAW}
    assert {s.frame for s in flown.setpoints} == {1}


def test_recorded_stream_back_in_enu_matches_the_trajectory_samples(flown, planned):
    t, pos, vel, _ = planned.trajectory.sample(RATE_HZ)
    enu, enu_vel = received_enu(distinct(flown.setpoints), flown.frame)
    # each trajectory sample the vehicle got: the nearest received setpoint is that sample (float32 on the wire)
    matched = []
    for k in range(len(t)):
        d = np.linalg.norm(enu - pos[k], axis=1)
        i = int(np.argmin(d))
        if d[i] < 1e-4 and np.linalg.norm(enu_vel[i] - vel[k]) < 1e-4:
            matched.append(i)
    assert len(matched) >= 0.95 * len(t)
    assert all(b > a for a, b in zip(matched, matched[1:]))  # in order


def test_vehicle_reaches_the_goal_within_the_acceptance_radius(flown, map1_flight):
    final_enu = flown.frame.ned_to_enu(np.array(flown.sim.position_ned))[0]
    assert np.linalg.norm(final_enu - np.array(map1_flight.goal)) <= map1_flight.vehicle.acceptance_radius_m
    assert flown.report.reached_goal and flown.report.goal_distance_m <= 0.5


def test_report_measures_tracking_and_clearance(flown, planned):
    r = flown.report
    assert r.tracking_samples > 50
    assert 0 < r.tracking_rms_m <= r.tracking_max_m < 0.4
    assert r.track_points_in_obstacles == 0
    assert r.min_clearance_m == pytest.approx(planned.problem.world.clearance(r.flown_enu).min())
    assert r.min_clearance_m > 0.1
    assert any("tracking error: max" in line for line in r.lines())


def test_ends_in_hold_with_the_stream_running_until_the_mode_changed(flown):
    sim = flown.sim
    assert modes.is_holding(sim.autopilot, sim.mode)
    left = [m for m in sim.modes if modes.is_offboard(sim.autopilot, m.mode)]
    assert left, "the vehicle never entered offboard"
    hold = next(m for m in sim.modes if m.vehicle_s > left[-1].vehicle_s)
    assert hold.reason == "DO_SET_MODE"  # commanded, not a failsafe
    last = flown.setpoints[-1].vehicle_s
    assert last >= hold.vehicle_s - 0.05  # the stream was still running when hold came
    assert last <= hold.vehicle_s + 1.0  # and stopped soon after
    assert flown.report.hold_confirmed


def test_speedup_made_it_faster_than_real_time(flown, planned):
    # the streamed flight's own wall time (arming, takeoff and settling come on top, and vary with CPU load)
    assert flown.report.wall_s < planned.trajectory.duration_s / 2
    assert flown.report.clock_ratio is None or flown.report.clock_ratio == pytest.approx(SPEEDUP, rel=0.1)


# ------------------------------------------------------------------------------------------- link loss

@pytest.mark.parametrize("kind", ["pymavlink", "mavsdk"])
def test_link_loss_mid_flight_ends_in_hold_with_a_flight_error(map1_flight, planned, kind):
    fake, sim = sim_at_start(map1_flight, "px4", speedup=SPEEDUP)
    cut = threading.Event()

    def cut_the_link() -> None:
        # from the 100th setpoint after the switch into OFFBOARD on, every packet is lost both ways
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and not cut.is_set():
            if sim.mode == "OFFBOARD" and len(sim.setpoints) > 130:
                fake.faults = FaultConfig(drop_in=1.0, drop_out=1.0)
                cut.set()
                return
            time.sleep(0.002)

    with fake:
        backend = make_backend(kind, fake)
        backend.open()
        watcher = threading.Thread(target=cut_the_link, daemon=True)
        watcher.start()
        try:
            flight = OffboardFlight(backend, map1_flight, planned.problem.world, planned.trajectory,
                                    options(link_timeout_s=0.5))
            started = time.monotonic()
            with pytest.raises(OffboardAborted) as caught:
                flight.run()
            took = time.monotonic() - started
        finally:
            cut.set()
            backend.close()
        time.sleep(0.3)  # > 1 s of vehicle time: the vehicle's own failsafe has acted
        mode = sim.mode
    err = caught.value
    assert isinstance(err, FlightError) and err.exit_code == 7
    text = str(err)
    assert text.startswith("link lost: nothing heard from the vehicle for") and "\n" not in text
    assert "into the trajectory" in text or "into the lead-in" in text
    assert "failsafe takes over" in text  # the hold command could not be confirmed over a dead link
    assert mode == "AUTO.LOITER"
    assert sim.modes[-1].reason == "offboard signal lost"
    assert any("Failsafe" in t for t in sim.statustexts)
    assert took < 20
    assert err.log.outcome.startswith("link lost")


# ------------------------------------------------------------------------------------------- other endings

def test_mavsdk_listening_with_udpin_discovers_a_sending_vehicle(map1_flight):
    from uavgso.sim.testing import free_udp_port

    port = free_udp_port()
    fake, sim = sim_at_start(map1_flight, "ardupilot", speedup=SPEEDUP, address=f"udpout:127.0.0.1:{port}")
    with fake:
        backend = MavsdkBackend(f"udpin://127.0.0.1:{port}", connect_timeout_s=5.0)
        backend.open()
        try:
            assert backend.autopilot == "ardupilot"  # from the compid-1 HEARTBEAT's autopilot field
            deadline = time.monotonic() + 3.0
            while (backend.status().position is None or not backend.status().mode) and time.monotonic() < deadline:
                time.sleep(0.01)
            status = backend.status()
            geo = backend.geo(2.0)
        finally:
            backend.close()
    assert status.position is not None and status.position.position_ned_m == pytest.approx(sim.position_ned, abs=0.01)
    assert status.mode == "STABILIZE" and not status.armed
    assert geo.origin.lat_deg == pytest.approx(sim.origin.lat_deg) and geo.home.alt_m == pytest.approx(488.0)


def test_a_pilot_taking_over_ends_the_stream_without_a_fight(map1_flight, planned):
    fake, sim = sim_at_start(map1_flight, "px4", speedup=SPEEDUP)
    with fake:
        backend = make_backend("pymavlink", fake)
        backend.open()
        pilot = Connection(fake.gcs_address, heartbeat_timeout_s=5.0, source_system=42)
        pilot.open()

        def take_over() -> None:
            deadline = time.monotonic() + 30
            while time.monotonic() < deadline:
                if sim.mode == "OFFBOARD" and len(sim.setpoints) > 120:
                    p1, p2, p3 = modes.flight_mode("px4", "POSCTL").set_mode_params(armed=True)
                    pilot.send("command_long", target_system=1, target_component=1, command=176, confirmation=0,
                               param1=p1, param2=p2, param3=p3, param4=0.0, param5=0.0, param6=0.0, param7=0.0)
                    return
                time.sleep(0.002)

        threading.Thread(target=take_over, daemon=True).start()
        try:
            with pytest.raises(OffboardAborted) as caught:
                OffboardFlight(backend, map1_flight, planned.problem.world, planned.trajectory, options()).run()
        finally:
            pilot.close()
            backend.close()
    assert "left offboard by itself (now POSCTL)" in str(caught.value)
    assert sim.mode == "POSCTL"  # not overridden: the pilot's choice stands
    assert sim.modes[-1].mode == "POSCTL"


def test_abort_from_another_thread_stops_safely(map1_flight, planned):
    fake, sim = sim_at_start(map1_flight, "px4", speedup=SPEEDUP)
    with fake:
        backend = make_backend("pymavlink", fake)
        backend.open()
        flight = OffboardFlight(backend, map1_flight, planned.problem.world, planned.trajectory, options())

        def stop_it() -> None:
            deadline = time.monotonic() + 30
            while time.monotonic() < deadline and not (sim.mode == "OFFBOARD" and len(sim.setpoints) > 100):
                time.sleep(0.002)
            flight.abort("operator abort")

        threading.Thread(target=stop_it, daemon=True).start()
        try:
            with pytest.raises(OffboardAborted) as caught:
                flight.run()
        finally:
            backend.close()
    err = caught.value
    assert str(err).startswith("operator abort; the vehicle was commanded to AUTO.LOITER")
    assert err.log.hold_confirmed and sim.mode == "AUTO.LOITER" and sim.modes[-1].reason == "DO_SET_MODE"
    report = flight.report(err.log)  # a partial report is still available
    assert report.outcome == "operator abort" and not report.reached_goal and report.tracking_samples > 0


def test_mavsdk_backend_knows_an_armed_vehicle_is_armed_as_soon_as_it_is_open(map1_flight):
    """The armed flag comes with MAVSDK's first callback, up to a heartbeat (1 s here) after connecting:
    read before it, a flying vehicle looked disarmed ("the vehicle is not armed", exit 7)."""
    fake, sim = sim_at_start(map1_flight, "px4", speedup=1.0)
    with fake:
        with Connection(f"udpout:127.0.0.1:{fake.port}", source_system=254) as conn:
            conn.send("command_long", target_system=1, target_component=1, command=400, confirmation=0,
                      param1=1.0, param2=0, param3=0, param4=0, param5=0, param6=0, param7=0)
            deadline = time.monotonic() + 5.0
            while not sim.armed and time.monotonic() < deadline:
                time.sleep(0.01)
        assert sim.armed
        for _ in range(3):
            backend = MavsdkBackend(f"udpout://127.0.0.1:{fake.port}", connect_timeout_s=5.0)
            backend.open()
            try:
                status = backend.status()
                assert status.armed and status.mode, status
            finally:
                backend.close()


# ------------------------------------------------------------------------------------------- no global origin

@pytest.mark.parametrize("kind", ["pymavlink", "mavsdk"])
def test_an_airborne_vehicle_without_a_global_origin_is_placed_by_its_home(map1_flight, planned, kind):
    """No GPS_GLOBAL_ORIGIN (indoors) and already flying, 4 m east of the start: taking the vehicle to stand
    on the ground below the start put the plan 2.5 m up and sideways, through obstacles, and the report
    (through the same wrong frame) said success. HOME_POSITION's geodetic and local positions place it."""
    from uavgso.geo import enu_to_geodetic
    from uavgso.sim.fake_autopilot import FakeAutopilot
    from uavgso.sim.vehicle import SimConfig, SimVehicle

    spec = map1_flight
    lat, lon, _ = enu_to_geodetic(np.array([[spec.start[0] + 4.0, spec.start[1], 0.0]]), spec.home)
    home = GeoPoint(spec.home.lat_deg, spec.home.lon_deg, spec.home.alt_amsl_m)
    fake = FakeAutopilot("px4", home=home)
    sim = SimVehicle(fake, SimConfig(speedup=SPEEDUP, spawn=GeoPoint(float(lat[0]), float(lon[0]), home.alt_m),
                                     origin=OFFSET_ORIGIN, global_origin=False))
    with fake:
        with Connection(fake.gcs_address, heartbeat_timeout_s=5.0) as conn:
            for command, p7 in ((400, 0.0), (22, float("nan"))):  # arm, take off to MIS_TAKEOFF_ALT (2.5 m)
                conn.send("command_long", target_system=1, target_component=1, command=command, confirmation=0,
                          param1=1.0 if command == 400 else 0.0, param2=0, param3=0, param4=float("nan"),
                          param5=float("nan"), param6=float("nan"), param7=p7)
                time.sleep(0.2)
        deadline = time.monotonic() + 10
        while sim.position_ned[2] > sim.ground_down_m - 2.4 and time.monotonic() < deadline:
            time.sleep(0.02)
        assert sim.armed and sim.position_ned[2] < sim.ground_down_m - 2.4
        backend = make_backend(kind, fake)
        backend.open()
        try:
            flight = OffboardFlight(backend, spec, planned.problem.world, planned.trajectory,
                                    FlightOptions(stream=options().stream, arm=False, acceleration=False))
            report = flight.run()
        finally:
            backend.close()
    truth = sim_frame(spec, sim)
    here = flight.frame.ned_to_enu([sim.position_ned])[0]
    assert here == pytest.approx(truth.ned_to_enu([sim.position_ned])[0], abs=0.01)  # the same mapping
    flown, _ = received_enu(distinct(list(sim.setpoints)), truth)
    bad = planned.problem.world.inside_inflated(flown)  # (the start lies on the map's edge: bounds not checked)
    assert not bad.any(), (flown[bad][:5], len(flown), flight.frame.describe(), truth.describe())
    assert report.reached_goal and np.linalg.norm(here - np.asarray(spec.goal)) < 0.5
    assert "HOME_POSITION" in flight.frame.method


# ------------------------------------------------------------------------------------------- braking

@pytest.mark.parametrize("brake_s", [1.5, 0.0])
def test_leaving_the_corridor_brakes_in_offboard_then_holds(map1_flight, planned, brake_s):
    """On a corridor violation the last setpoint is streamed at rest until the vehicle has slowed (the
    autopilot's own hold brakes gently: PX4 SIH went 1-1.4 m past the trip point), and hold follows."""
    fake, sim = sim_at_start(map1_flight, "px4", speedup=SPEEDUP)
    with fake:
        backend = make_backend("pymavlink", fake)
        backend.open()
        try:
            opts = FlightOptions(stream=options(brake_s=brake_s).stream, arm=True, acceleration=False,
                                 corridor_m=0.02)
            flight = OffboardFlight(backend, map1_flight, planned.problem.world, planned.trajectory, opts)
            with pytest.raises(OffboardAborted) as caught:
                flight.run()
        finally:
            backend.close()
    assert "left the corridor" in str(caught.value) and caught.value.log.hold_confirmed
    hold = modes.mode_for_role("px4", "hold")
    command = max((c for c in sim.commands if c.command == 176 and int(c.params[1]) == hold.param2),
                  key=lambda c: c.vehicle_s)
    before = [s for s in sim.setpoints if s.vehicle_s < command.vehicle_s]
    moving = max(s.vehicle_s for s in before if any(s.velocity))
    at_rest = [s for s in before if s.vehicle_s > moving]
    if brake_s == 0:
        assert len(at_rest) <= 1  # hold right after the last moving setpoint
        return
    assert len({s.position for s in at_rest}) <= 1  # braked towards one point
    assert command.vehicle_s - moving <= brake_s + 0.3
    # hold came once the vehicle had slowed, or when braking had taken brake_s
    heard = [p for p in caught.value.log.positions if p.wall_s < command.wall_s]
    slowed = np.linalg.norm(heard[-1].velocity_ned_m_s) < 0.35
    assert slowed or command.vehicle_s - moving >= brake_s - 0.2, (heard[-1], command.vehicle_s - moving)
    assert modes.is_holding("px4", sim.mode)


# ------------------------------------------------------------------------------------------- position accuracy

@pytest.mark.parametrize("kind", ["pymavlink", "mavsdk"])
def test_a_vehicle_less_sure_of_its_position_than_the_margin_is_not_flown(map1_flight, planned, kind):
    """ESTIMATOR_STATUS states 0.3 m, the mission keeps 0.1 m from the obstacles: its true track could enter
    them while its estimate stays clear (PX4 SIH grazed a wall so), so the flight is refused before arming."""
    from uavgso.sim.fake_autopilot import FakeAutopilot
    from uavgso.sim.vehicle import SimConfig, SimVehicle, spawn_below_start

    spec = map1_flight
    fake = FakeAutopilot("px4", home=GeoPoint(spec.home.lat_deg, spec.home.lon_deg, spec.home.alt_amsl_m))
    sim = SimVehicle(fake, SimConfig(speedup=SPEEDUP, spawn=spawn_below_start(spec), origin=OFFSET_ORIGIN,
                                     stated_accuracy_m=0.3))
    with fake:
        backend = make_backend(kind, fake)
        backend.open()
        try:
            assert backend.position_accuracy(3.0) == pytest.approx((0.3, 0.3))
            flight = OffboardFlight(backend, spec, planned.problem.world, planned.trajectory, options())
            with pytest.raises(FlightError) as caught:
                flight.run()
        finally:
            backend.close()
    text = str(caught.value)
    assert caught.value.exit_code == 7 and "0.30 m horizontally" in text and "0.1 m safety margin" in text
    assert not sim.armed and not sim.setpoints
