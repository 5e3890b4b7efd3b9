"""``uavgso fly --mode auto`` on real ArduCopter SITL (at 4x): Maps 1-3 complete inside the corridor, and a
corridor narrower than any vehicle keeps ends in a confirmed hold (auto_checks.py)."""

from __future__ import annotations

import pytest

from .auto_checks import MAPS, assert_held_on_leaving_the_corridor, check_map, fly_auto
from .conftest import skip_module_without_autopilots
from .flights import ready

skip_module_without_autopilots()
pytestmark = pytest.mark.sitl


@pytest.fixture(scope="module")
def ardupilot(ardupilot_sitl_4x):
    return ready(ardupilot_sitl_4x)


@pytest.mark.parametrize("name", MAPS)
def test_ardupilot_auto_flight_is_safe(ardupilot, name):
    check_map(ardupilot, name)


def test_ardupilot_auto_corridor_too_small_ends_in_a_confirmed_hold(ardupilot):
    assert_held_on_leaving_the_corridor(fly_auto(ardupilot, "map1", "--corridor-m", "0.03"))
