"""Offboard flights on the real autopilots: PX4 OFFBOARD and ArduPilot GUIDED, both backends, maps 1-3.

Each flight is ``uavgso fly missions/flight/mapN.yaml --arm`` as a user runs it; the flown track is also
recorded independently on the autopilot's other link. A flight passes when it exits 0, its own report
says it stayed in the corridor and out of the inflated obstacles, and the witness agrees.

ArduCopter flies all three maps. PX4 SIH strays 0.55-0.8 m from the path (its own position estimate
wanders 0.3-0.55 m at hover), more than Maps 1 and 3 have room for (at most 0.6 m beside a 0.1 m safety
margin; docs/benchmarks.md): there ``fly`` holds it and exits 7, and braking from the corridor's edge can
still carry it into the margin, so those flights are measured by benchmarks/bench_sitl_flights.py, not
asserted here; PX4 flies Map 2. A deliberately too narrow corridor must end in a confirmed hold and exit 7
on both.
"""

from __future__ import annotations

import pytest

from uavgso.spec import load_mission

from .conftest import skip_module_without_autopilots
from .flights import (FLIGHT_MISSIONS, RTL_PARAMS, fly, planned_path, return_home, set_params, wait_until_armable,
                      witness_check)

skip_module_without_autopilots()
pytestmark = pytest.mark.sitl

MAPS = {"px4": ("map2",), "ardupilot": ("map1", "map2", "map3")}
FLIGHTS = [(kind, mission, backend) for kind, maps in MAPS.items() for mission in maps
           for backend in ("pymavlink", "mavsdk")]


def mavsdk_url(connection: str) -> str:
    kind, host, port = connection.split(":")
    return f"{'udpin' if kind == 'udpin' else 'tcpout'}://{host}:{port}"


def _ready(sitl):
    set_params(sitl.connection, RTL_PARAMS[sitl.kind], timeout_s=60.0)
    wait_until_armable(sitl.connection)
    return sitl


@pytest.fixture(scope="module")
def px4_flights(px4_sitl):
    """PX4 ready to fly: short RTLs between flights, armable."""
    return _ready(px4_sitl)


@pytest.fixture(scope="module")
def ardupilot_flights(ardupilot_sitl):
    """ArduPilot ready to fly (arming is refused for ~40 s after a fresh start)."""
    return _ready(ardupilot_sitl)


def fly_and_check(sitl, mission: str, backend: str, *args: str):
    path = FLIGHT_MISSIONS / f"{mission}.yaml"
    connection = sitl.connection if backend == "pymavlink" else mavsdk_url(sitl.connection)
    try:
        flight = fly(connection, sitl.second, path, "--backend", backend, *args)
    finally:
        return_home(sitl.connection)
    spec = load_mission(path)
    return flight, spec, witness_check(spec, flight.track, planned_path(spec))


def one_line_error(stderr: str) -> str:
    errors = [line for line in stderr.splitlines() if line.startswith("uavgso: error:")]
    assert len(errors) == 1 and "Traceback" not in stderr, stderr[-2000:]
    return errors[0]


@pytest.mark.parametrize("kind,mission,backend", FLIGHTS, ids=[f"{k}-{m}-{b}" for k, m, b in FLIGHTS])
def test_offboard_flight_stays_in_its_corridor(request, kind, mission, backend):
    autopilot = request.getfixturevalue(f"{kind}_flights")
    flight, spec, witness = fly_and_check(autopilot, mission, backend)
    assert witness.inside == 0, witness
    assert flight.code == 0, flight.stderr[-2000:]
    report = flight.report
    assert report["outcome"] == "completed" and report["reached_goal"] and report["safe"]
    assert report["track_points_in_obstacles"] == 0 and report["max_deviation_m"] <= spec.corridor_m
    assert report["hold_confirmed"]
    assert witness.points > 50, witness
    assert witness.max_deviation_m <= spec.corridor_m + 0.15, witness  # the same track, 10 Hz, another message


@pytest.mark.parametrize("kind", ["px4", "ardupilot"])
def test_a_corridor_narrower_than_the_vehicle_ends_in_hold_and_exit_7(request, kind):
    autopilot = request.getfixturevalue(f"{kind}_flights")
    flight, _, witness = fly_and_check(autopilot, "map1", "pymavlink", "--corridor-m", "0.03")
    assert flight.code == 7, flight.stderr[-2000:]
    error = one_line_error(flight.stderr)
    assert "left the corridor" in error and "commanded to" in error and "not confirmed" not in error, error
    assert witness.inside == 0
