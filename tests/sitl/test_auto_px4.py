"""``uavgso fly --mode auto`` on real PX4 SITL (SIH): Maps 1-3 refused before arming (their 0.1 m margin is below
the 0.29 m accuracy PX4 states), the wide map *safe or stopped* (auto_checks.py), and a too narrow corridor
ends in a confirmed hold."""

from __future__ import annotations

import pytest

from .auto_checks import MAPS, assert_held_on_leaving_the_corridor, check_map, fly_auto
from .conftest import skip_module_without_autopilots
from .flights import assert_refused_for_its_accuracy, ready

skip_module_without_autopilots()
pytestmark = pytest.mark.sitl


@pytest.fixture(scope="module")
def px4(px4_sitl):
    return ready(px4_sitl)


@pytest.mark.parametrize("name", MAPS)
def test_px4_auto_flight_of_a_map_with_a_margin_below_its_accuracy_is_refused(px4, name):
    assert_refused_for_its_accuracy(fly_auto(px4, name))


def test_px4_auto_flight_is_safe_or_stopped(px4):
    check_map(px4, "wide")


def test_px4_auto_corridor_too_small_ends_in_a_confirmed_hold(px4):
    assert_held_on_leaving_the_corridor(fly_auto(px4, "wide", "--corridor-m", "0.03"))
