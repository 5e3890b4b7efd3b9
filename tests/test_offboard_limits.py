"""The vehicle's own limits lower the mission's before a flight, the jerk and the vertical speeds too."""

from __future__ import annotations

from uavgso.offboard.limits import VehicleLimits, flight_vehicle
from uavgso.spec import VehicleSpec


def test_each_limit_is_lowered_to_the_vehicles_own():
    mission = VehicleSpec(cruise_speed_m_s=2.0, max_speed_m_s=3.0, max_accel_m_s2=2.0, max_jerk_m_s3=6.0,
                          max_climb_m_s=3.0, max_descent_m_s=1.5)
    own = VehicleLimits(horizontal_m_s=12.0, climb_m_s=2.5, descent_m_s=1.0, accel_m_s2=3.0, jerk_m_s3=4.0)
    flown = flight_vehicle(mission, own)
    assert flown.max_speed_m_s == 1.0 and flown.cruise_speed_m_s == 1.0  # the one cap of blend and rest
    assert flown.max_accel_m_s2 == 2.0 and flown.max_jerk_m_s3 == 4.0
    assert flown.max_climb_m_s == 2.5 and flown.max_descent_m_s == 1.0


def test_unknown_limits_leave_the_missions():
    mission = VehicleSpec()
    assert flight_vehicle(mission, VehicleLimits()) == mission
