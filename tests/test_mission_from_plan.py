"""A planned mission, compiled: every waypoint comes back within 1 cm, and every leg the vehicle flies is clear."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import MISSIONS
from uavgso.geo import geodetic_to_enu
from uavgso.mission.compiler import compile_plan
from uavgso.mission.items import MavCmd
from uavgso.pipeline import run_pipeline
from uavgso.mission_file import load_mission


@pytest.mark.parametrize("name", ["map1", "map3", "map2-fig7"])
@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_compiled_waypoints_round_trip_and_legs_are_clear(name, autopilot):
    spec = load_mission(MISSIONS / f"{name}.yaml")
    out = run_pipeline(spec, population=12, iterations=12, seed=2)
    plan = compile_plan(out.waypoints, spec, autopilot)
    flown = plan.mission[1:] if autopilot == "ardupilot" else plan.mission  # ArduPilot: seq 0 is home
    wps = [it for it in flown if it.command == MavCmd.NAV_WAYPOINT]
    assert len(wps) == len(out.waypoints)
    back = geodetic_to_enu(np.array([it.x for it in wps]) / 1e7, np.array([it.y for it in wps]) / 1e7,
                           np.array([it.z for it in wps]), spec.home)
    assert np.max(np.linalg.norm(back - out.waypoints, axis=1)) < 0.01
    assert all(it.param2 > 0 for it in wps)
    assert out.problem.world.segments_free(back[:-1], back[1:]).all()
