"""Offboard flights on real PX4 SITL (SIH quad, OFFBOARD), both backends.

PX4 SIH states its position accuracy as 0.29 m (ESTIMATOR_STATUS), and its estimate wandered up to half a
metre from the simulator's truth: one flight of Map 1 its estimate called clear grazed a wall. Maps 1-3 keep
0.1 m from the obstacles (their 1.5 m gaps leave no more), so `fly` refuses them on PX4 before arming.
missions/flight/wide.yaml keeps 0.4 m: there every flight must be *safe or stopped*: exit 0 with a safe
report, a witness that agrees and a true track clear of the inflated obstacles, or exit 7 after a confirmed
hold, naming the corridor, with a true track clear of the obstacles.
"""

from __future__ import annotations

import signal

import pytest
from uavgso.mission_file import load_mission

from .conftest import skip_module_without_autopilots
from .flights import (FLIGHT_MISSIONS, assert_completed_in_corridor, assert_held_on_leaving_the_corridor,
                      assert_refused_for_its_accuracy, assert_truth_clear, fly_and_check, fly_and_signal, ready,
                      return_home)

skip_module_without_autopilots()
pytestmark = pytest.mark.sitl

BACKENDS = ("pymavlink", "mavsdk")


@pytest.fixture(scope="module")
def px4(px4_sitl):
    return ready(px4_sitl)


@pytest.mark.parametrize("mission", ["map1", "map2", "map3"])
def test_maps_with_a_margin_below_the_stated_accuracy_are_refused_before_arming(px4, mission):
    flight, _, _ = fly_and_check(px4, mission, "pymavlink")
    assert_refused_for_its_accuracy(flight)
    assert len(flight.track) == 0 or abs(flight.track.enu[:, 2]).max() < 0.5  # it never took off


@pytest.mark.parametrize("backend", BACKENDS)
def test_offboard_flight_is_safe_or_stopped(px4, backend):
    flight, spec, witness = fly_and_check(px4, "wide", backend)
    if flight.code == 7:
        assert_held_on_leaving_the_corridor(flight)
        assert_truth_clear(flight, spec, inflated=False)  # braking from the corridor's edge can reach the margin
    else:
        assert_completed_in_corridor(flight, spec, witness)


def test_a_corridor_narrower_than_the_vehicle_ends_in_hold_and_exit_7(px4):
    flight, spec, witness = fly_and_check(px4, "wide", "pymavlink", "--corridor-m", "0.03")
    assert_held_on_leaving_the_corridor(flight)
    assert witness.inside == 0
    assert_truth_clear(flight, spec, inflated=True)


@pytest.mark.parametrize("sig,code,said", [(signal.SIGINT, 130, "interrupted"),
                                           (signal.SIGTERM, 143, "terminated (SIGTERM)")], ids=["SIGINT", "SIGTERM"])
def test_a_signal_mid_flight_ends_in_a_confirmed_hold(px4, sig, code, said):
    """Ctrl-C, or SIGTERM from systemd / docker stop, 3 s into offboard: PX4 holds (Hold, not the
    offboard-loss failsafe) before uavgso exits, and stays there."""
    mission = FLIGHT_MISSIONS / "wide.yaml"
    try:
        done = fly_and_signal(px4.connection, px4.second, "px4", mission, sig)
    finally:
        return_home(px4.connection, px4.home)
    assert done.code == code, done.stderr[-2000:]
    assert f"uavgso: {said}: the vehicle was commanded to hold" in done.stderr, done.stderr[-2000:]
    assert "Traceback" not in done.stderr and "not confirmed" not in done.stderr
    assert done.modes_after and set(done.modes_after) == {"AUTO.LOITER"}, done.modes_after
    spec = load_mission(mission)
    assert_truth_clear(done, spec, inflated=True)
