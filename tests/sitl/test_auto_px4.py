"""``uavgso fly --mode auto`` on real PX4 SITL (SIH): Maps 1-3 *safe or stopped* (its position estimate wanders
more than the maps' gaps leave, auto_checks.py), and a too narrow corridor ends in a confirmed hold."""

from __future__ import annotations

import pytest

from .auto_checks import MAPS, assert_held_on_leaving_the_corridor, check_map, fly_auto
from .conftest import skip_module_without_autopilots
from .flights import ready

skip_module_without_autopilots()
pytestmark = pytest.mark.sitl


@pytest.fixture(scope="module")
def px4(px4_sitl):
    return ready(px4_sitl)


@pytest.mark.parametrize("name", MAPS)
def test_px4_auto_flight_is_safe_or_stopped(px4, name):
    check_map(px4, name)


def test_px4_auto_corridor_too_small_ends_in_a_confirmed_hold(px4):
    assert_held_on_leaving_the_corridor(fly_auto(px4, "map1", "--corridor-m", "0.03"))
