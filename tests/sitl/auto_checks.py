"""Checks of ``uavgso fly --mode auto`` on a real SITL autopilot, watched by a witness on the second link
(test_auto_ardupilot.py and test_auto_px4.py: one autopilot per module).

Each flight of missions/flight/map1-3 must be *safe or stopped*: exit 0 with every item passed, a safe
report and a witness track (GLOBAL_POSITION_INT) that never enters an obstacle inflated by the safety
margin and stays in the corridor up to the goal; or exit 7 after a confirmed hold, naming the corridor.
ArduCopter completes all three; PX4 SIH's position estimate wanders 0.6-0.9 m from its own setpoint
(docs/auto-flight.md), more than these maps' gaps leave, so its flights may end held. A corridor far
smaller than any vehicle keeps ends in a confirmed hold on both.
"""

from __future__ import annotations

import numpy as np

from uavgso.geometry import World
from uavgso.offboard.corridor import polyline_distance
from uavgso.mission_file import load_mission

from .flights import FLIGHT_MISSIONS, Flight, assert_held_on_leaving_the_corridor, assert_truth_clear, fly, return_home

MAPS = ("map1", "map2", "map3")


def fly_auto(sitl, name: str, *args: str) -> Flight:  # noqa: ANN001
    # --max-lead-in-m: the vehicle stands about 2 m from the start (the fixture's home, where RTL brings it back)
    try:
        return fly(sitl.connection, sitl.second, FLIGHT_MISSIONS / f"{name}.yaml", "--mode", "auto",
                   "--max-lead-in-m", "8", "--speedup", f"{sitl.speedup:g}", *args)
    finally:
        return_home(sitl.connection, sitl.home)


def assert_completed_in_corridor(flight: Flight, name: str) -> None:
    spec = load_mission(FLIGHT_MISSIONS / f"{name}.yaml")
    assert flight.code == 0, flight.stderr[-2000:]
    report = flight.report
    assert report["outcome"] == "completed" and report["items_passed"] == report["items_total"], report
    assert report["safe"] and report["corridor_m"] == spec.corridor_m
    assert report["max_deviation_m"] <= spec.corridor_m and report["track_points_in_obstacles"] == 0, report
    if spec.mission.end in ("rtl", "land"):
        assert report["landed"], report
    track = flight.track.between(report["started_wall_s"], report["ended_wall_s"])
    assert len(track) > 50, "the witness recorded almost nothing"
    world = World.from_spec(spec, margin=spec.safety_margin_m)
    inside = world.inside_inflated(track.enu)
    assert not inside.any(), f"the witness saw the vehicle inside an inflated obstacle at {track.enu[inside][0]}"
    assert_truth_clear(flight, spec, inflated=True)
    to_goal = flight.track.between(report["started_wall_s"], report["goal_wall_s"])
    off = polyline_distance(to_goal.enu, np.array(report["flight_path_enu"]))
    # the same track, 10 Hz, from another message (its estimate's global form)
    assert off.max() <= spec.corridor_m + 0.25, f"the witness saw the vehicle {off.max():.2f} m off the path"


def check_map(sitl, name: str) -> None:  # noqa: ANN001
    flight = fly_auto(sitl, name)
    if flight.code == 7 and sitl.kind == "px4":
        assert_held_on_leaving_the_corridor(flight)
        spec = load_mission(FLIGHT_MISSIONS / f"{name}.yaml")
        inside = World.from_spec(spec, margin=spec.safety_margin_m).inside_inflated(flight.track.enu)
        assert not inside.any(), "the witness saw the held vehicle inside an inflated obstacle"
        assert_truth_clear(flight, spec, inflated=False)
    else:
        assert_completed_in_corridor(flight, name)
