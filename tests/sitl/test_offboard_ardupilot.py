"""Offboard flights on real ArduCopter SITL (GUIDED): Maps 1-3, both backends, and a too narrow corridor.

Each flight is ``uavgso fly missions/flight/mapN.yaml --arm`` as a user runs it; the flown track is also
recorded independently on ArduPilot's other link (SERIAL1). A flight passes when it exits 0, its own
report says it stayed in the corridor and out of the inflated obstacles, and the witness agrees.
"""

from __future__ import annotations

import pytest

from .conftest import skip_module_without_autopilots
from .flights import assert_completed_in_corridor, assert_held_on_leaving_the_corridor, fly_and_check, ready

skip_module_without_autopilots()
pytestmark = pytest.mark.sitl

FLIGHTS = [(mission, backend) for mission in ("map1", "map2", "map3") for backend in ("pymavlink", "mavsdk")]


@pytest.fixture(scope="module")
def ardupilot(ardupilot_sitl):
    """ArduPilot ready to fly (arming is refused for ~40 s after a fresh start)."""
    return ready(ardupilot_sitl)


@pytest.mark.parametrize("mission,backend", FLIGHTS, ids=[f"{m}-{b}" for m, b in FLIGHTS])
def test_offboard_flight_stays_in_its_corridor(ardupilot, mission, backend):
    assert_completed_in_corridor(*fly_and_check(ardupilot, mission, backend))


def test_a_corridor_narrower_than_the_vehicle_ends_in_hold_and_exit_7(ardupilot):
    flight, _, witness = fly_and_check(ardupilot, "map1", "pymavlink", "--corridor-m", "0.03")
    assert_held_on_leaving_the_corridor(flight)
    assert witness.inside == 0
