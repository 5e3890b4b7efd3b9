"""Offboard flights on the real autopilots: PX4 OFFBOARD and ArduPilot GUIDED, both backends, maps 1-3.

Each flight is ``uavgso fly missions/flight/mapN.yaml --arm`` as a user runs it; the flown track is also
recorded independently on the autopilot's other link. Every flight must be *safe or stopped*: exit 0 with
a report that says it stayed in the corridor and out of the inflated obstacles (and a witness that
agrees), or exit 7 after a confirmed hold, naming the violation; never an unsafe flight reported as a
success. Where the vehicle's measured deviation fits the map's corridor the flight must complete: all of
ArduPilot's, and PX4's on Map 2. PX4 SIH strays 0.55-0.8 m from the path (its own position estimate
wanders 0.3-0.55 m at hover), while Maps 1 and 3 leave room for at most 0.6 m beyond a 0.1 m safety
margin (docs/benchmarks.md), so there it may end in a hold. A deliberately too narrow corridor must end
in a confirmed hold and exit 7.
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


#: (autopilot, mission) flights that may end in a hold: the vehicle strays more than the map has room for.
MAY_HOLD = {("px4", "map1"), ("px4", "map3")}


def one_line_error(stderr: str) -> str:
    errors = [line for line in stderr.splitlines() if line.startswith("uavgso: error:")]
    assert len(errors) == 1 and "Traceback" not in stderr, stderr[-2000:]
    return errors[0]


@pytest.mark.parametrize("mission,backend", FLIGHTS, ids=[f"{m}-{b}" for m, b in FLIGHTS])
def test_offboard_flight_is_safe_or_stopped(autopilot, mission, backend):
    flight, spec, witness = fly_and_check(autopilot, mission, backend)
    assert witness.inside == 0, witness  # whatever the outcome, the vehicle never entered an inflated obstacle
    if flight.code == 7 and (autopilot.kind, mission) in MAY_HOLD:
        error = one_line_error(flight.stderr)
        assert "left the corridor" in error and "commanded to" in error and "not confirmed" not in error, error
        return
    assert flight.code == 0, flight.stderr[-2000:]
    report = flight.report
    assert report["outcome"] == "completed" and report["reached_goal"] and report["safe"]
    assert report["track_points_in_obstacles"] == 0 and report["max_deviation_m"] <= spec.corridor_m
    assert report["hold_confirmed"]
    assert witness.points > 50, witness
    assert witness.max_deviation_m <= spec.corridor_m + 0.15, witness  # the same track, 10 Hz, another message


def test_a_corridor_narrower_than_the_vehicle_ends_in_hold_and_exit_7(autopilot):
    flight, _, witness = fly_and_check(autopilot, "map1", "pymavlink", "--corridor-m", "0.03")
    assert flight.code == 7, flight.stderr[-2000:]
    error = one_line_error(flight.stderr)
    assert "left the corridor" in error and "commanded to" in error and "not confirmed" not in error, error
    assert witness.inside == 0
