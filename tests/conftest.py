"""Shared fixtures: the shipped missions and small hand-made maps."""

from __future__ import annotations

from pathlib import Path

import pytest

from uavgso.problem import build_problem
from uavgso.mission_file import load_mission, parse_mission

MISSIONS = Path(__file__).resolve().parent.parent / "missions"


def small_spec(obstacles=(), *, step=0.5, bounds=((0, 0, 0), (5, 5, 3)), start=(0, 0, 0), goal=(5, 5, 3),
               margin=0.0, **extra):
    data = {"name": "small", "home": {"lat_deg": 47.397742, "lon_deg": 8.545594, "alt_amsl_m": 488.0},
            "bounds": {"min": list(bounds[0]), "max": list(bounds[1])}, "grid": {"step_m": step},
            "safety_margin_m": margin, "obstacles": list(obstacles), "start": list(start), "goal": list(goal)}
    data.update(extra)
    return parse_mission(data)


@pytest.fixture(scope="session")
def map1():
    return load_mission(MISSIONS / "map1.yaml")


@pytest.fixture(scope="session")
def map1_flight():
    """Map 1 with the margins flights use (missions/flight/map1.yaml): flights are watched against its corridor."""
    return load_mission(MISSIONS / "flight" / "map1.yaml")


@pytest.fixture(scope="session")
def map1_problem(map1):
    return build_problem(map1)
