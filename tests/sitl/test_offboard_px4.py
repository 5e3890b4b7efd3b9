"""Offboard flights on real PX4 SITL (SIH quad, OFFBOARD): Maps 1-3, both backends, and a too narrow corridor.

PX4 SIH strays 0.5-0.8 m from the planned path (its own position estimate wanders 0.3-0.55 m from a fixed
setpoint at hover), while Maps 1-3 leave room for at most 0.6 m beside a 0.1 m safety margin. So every
flight must be *safe or stopped*: exit 0 with a safe report and a witness that agrees, or exit 7 after a
confirmed hold, naming the corridor; never an unsafe track reported as a success. (Braking from the
corridor's edge can still carry the vehicle into the margin: docs/benchmarks.md has the measurements.)
"""

from __future__ import annotations

import signal

import pytest
from uavgso.geometry import World
from uavgso.spec import load_mission

from .conftest import skip_module_without_autopilots
from .flights import (FLIGHT_MISSIONS, assert_completed_in_corridor, assert_held_on_leaving_the_corridor,
                      assert_truth_clear, fly_and_check, fly_and_signal, ready, return_home)

skip_module_without_autopilots()
pytestmark = pytest.mark.sitl

FLIGHTS = [(mission, backend) for mission in ("map1", "map2", "map3") for backend in ("pymavlink", "mavsdk")]


@pytest.fixture(scope="module")
def px4(px4_sitl):
    return ready(px4_sitl)


@pytest.mark.parametrize("mission,backend", FLIGHTS, ids=[f"{m}-{b}" for m, b in FLIGHTS])
def test_offboard_flight_is_safe_or_stopped(px4, mission, backend):
    flight, spec, witness = fly_and_check(px4, mission, backend)
    if flight.code == 7:
        assert_held_on_leaving_the_corridor(flight)
        assert_truth_clear(flight, spec, inflated=False)  # braking from the corridor's edge can reach the margin
    else:
        assert_completed_in_corridor(flight, spec, witness)


def test_a_corridor_narrower_than_the_vehicle_ends_in_hold_and_exit_7(px4):
    flight, _, witness = fly_and_check(px4, "map1", "pymavlink", "--corridor-m", "0.03")
    assert_held_on_leaving_the_corridor(flight)
    assert witness.inside == 0


@pytest.mark.parametrize("sig,code,said", [(signal.SIGINT, 130, "interrupted"),
                                           (signal.SIGTERM, 143, "terminated (SIGTERM)")], ids=["SIGINT", "SIGTERM"])
def test_a_signal_mid_flight_ends_in_a_confirmed_hold(px4, sig, code, said):
    """Ctrl-C, or SIGTERM from systemd / docker stop, 3 s into offboard: PX4 holds (Hold, not the
    offboard-loss failsafe) before uavgso exits, and stays there."""
    mission = FLIGHT_MISSIONS / "map1.yaml"
    try:
        done = fly_and_signal(px4.connection, px4.second, "px4", mission, sig)
    finally:
        return_home(px4.connection, px4.home)
    assert done.code == code, done.stderr[-2000:]
    assert f"uavgso: {said}: the vehicle was commanded to hold" in done.stderr, done.stderr[-2000:]
    assert "Traceback" not in done.stderr and "not confirmed" not in done.stderr
    assert done.modes_after and set(done.modes_after) == {"AUTO.LOITER"}, done.modes_after
    spec = load_mission(mission)
    assert not World.from_spec(spec, margin=spec.safety_margin_m).inside_inflated(done.track.enu).any()
