"""Offboard flights on the real autopilots: PX4 OFFBOARD and ArduPilot GUIDED, both backends, maps 1-3.

Each flight is ``uavgso fly missions/flight/mapN.yaml --arm`` as a user runs it; the flown track is also
recorded independently on the autopilot's other link. A flight passes when it exits 0, its own report
says it stayed in the corridor and out of the inflated obstacles, and the witness agrees. A deliberately
too narrow corridor must end in a confirmed hold and exit 7.
"""

from __future__ import annotations

import pytest

from uavgso.spec import load_mission

from .conftest import skip_module_without_autopilots
from .flights import (FLIGHT_MISSIONS, RTL_PARAMS, fly, planned_path, return_home, set_params, wait_until_armable,
                      witness_check)

skip_module_without_autopilots()
pytestmark = pytest.mark.sitl

FLIGHTS = [(mission, backend) for mission in ("map1", "map2", "map3") for backend in ("pymavlink", "mavsdk")]


def mavsdk_url(connection: str) -> str:
    kind, host, port = connection.split(":")
    return f"{'udpin' if kind == 'udpin' else 'tcpout'}://{host}:{port}"


@pytest.fixture(scope="module", params=["px4", "ardupilot"])
def autopilot(request):
    sitl = request.getfixturevalue(f"{request.param}_sitl")
    set_params(sitl.connection, RTL_PARAMS[sitl.kind], timeout_s=60.0)
    wait_until_armable(sitl.connection)
    return sitl


def fly_and_check(sitl, mission: str, backend: str, *args: str):
    path = FLIGHT_MISSIONS / f"{mission}.yaml"
    connection = sitl.connection if backend == "pymavlink" else mavsdk_url(sitl.connection)
    try:
        flight = fly(connection, sitl.second, path, "--backend", backend, *args)
    finally:
        return_home(sitl.connection)
    spec = load_mission(path)
    return flight, spec, witness_check(spec, flight.track, planned_path(spec))


@pytest.mark.parametrize("mission,backend", FLIGHTS, ids=[f"{m}-{b}" for m, b in FLIGHTS])
def test_offboard_flight_stays_in_its_corridor(autopilot, mission, backend):
    flight, spec, witness = fly_and_check(autopilot, mission, backend)
    assert flight.code == 0, flight.stderr[-2000:]
    report = flight.report
    assert report["outcome"] == "completed" and report["reached_goal"] and report["safe"]
    assert report["track_points_in_obstacles"] == 0 and report["max_deviation_m"] <= spec.corridor_m
    assert report["hold_confirmed"]
    assert witness.points > 50 and witness.inside == 0, witness
    assert witness.max_deviation_m <= spec.corridor_m + 0.1, witness  # the witness sees the same track, 10 Hz


def test_a_corridor_narrower_than_the_vehicle_ends_in_hold_and_exit_7(autopilot):
    flight, _, witness = fly_and_check(autopilot, "map1", "pymavlink", "--corridor-m", "0.03")
    assert flight.code == 7, flight.stderr[-2000:]
    error = [line for line in flight.stderr.splitlines() if line.startswith("uavgso: error:")]
    assert len(error) == 1 and "left the corridor" in error[0] and "commanded to" in error[0], flight.stderr
    assert "not confirmed" not in error[0]
    assert witness.inside == 0
