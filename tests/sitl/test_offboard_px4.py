"""Offboard flights on real PX4 SITL (SIH quad, OFFBOARD): Maps 1-3, both backends, and a too narrow corridor.

PX4 SIH strays 0.5-0.8 m from the planned path (its own position estimate wanders 0.3-0.55 m from a fixed
setpoint at hover), while Maps 1-3 leave room for at most 0.6 m beside a 0.1 m safety margin. So every
flight must be *safe or stopped*: exit 0 with a safe report and a witness that agrees, or exit 7 after a
confirmed hold, naming the corridor; never an unsafe track reported as a success. (Braking from the
corridor's edge can still carry the vehicle into the margin: docs/benchmarks.md has the measurements.)
"""

from __future__ import annotations

import pytest

from .conftest import skip_module_without_autopilots
from .flights import assert_completed_in_corridor, assert_held_on_leaving_the_corridor, fly_and_check, ready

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
    else:
        assert_completed_in_corridor(flight, spec, witness)


def test_a_corridor_narrower_than_the_vehicle_ends_in_hold_and_exit_7(px4):
    flight, _, witness = fly_and_check(px4, "map1", "pymavlink", "--corridor-m", "0.03")
    assert_held_on_leaving_the_corridor(flight)
    assert witness.inside == 0
