"""Offboard building blocks without a link: modes, the ENU <-> local NED mapping, setpoint sampling,
the scheduler and the type masks."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uavgso.mission.items import GeoPoint
from uavgso.autopilot import modes
from uavgso.offboard.correction import CorrectionOptions, TrackingCorrection
from uavgso.offboard.frames import (LocalFrame, frame_from_here, frame_from_home, frame_from_vehicle,
                                    yaw_enu_to_ned_deg)
from uavgso.offboard.pymavlink_backend import type_mask
from uavgso.offboard.scheduler import RateScheduler
from uavgso.offboard.setpoints import path_yaw_deg, rest_to_rest, sample_setpoints, series_to_enu
from uavgso.pipeline import run_pipeline


@pytest.fixture(scope="module")
def planned(map1):
    return run_pipeline(map1)


def test_mode_numbers_match_the_mavlink_reference():
    assert modes.flight_mode("px4", "OFFBOARD").custom_mode == 393216
    assert modes.flight_mode("px4", "AUTO.LOITER").custom_mode == 50593792
    assert modes.flight_mode("px4", "auto.mission").set_mode_params(armed=True) == (129.0, 4.0, 4.0)
    assert modes.mode_for_role("ardupilot", "offboard").custom_mode == 4
    assert [modes.mode_for_role("ardupilot", r).param2 for r in ("hold", "brake", "mission", "rtl")] == [17, 17, 3, 6]
    assert modes.mode_from_heartbeat("px4", 50593792) == "AUTO.LOITER"
    assert modes.mode_from_heartbeat("ardupilot", 17) == "BRAKE"
    assert modes.mode_from_command("px4", 6, 0).name == "OFFBOARD"
    assert modes.mode_from_command("px4", 4, 99) is None and modes.mode_from_command("ardupilot", 99, 0) is None
    with pytest.raises(ValueError):
        modes.flight_mode("px4", "GUIDED")


def test_type_masks_are_the_ones_mavsdk_sends():
    assert type_mask(False) == 2496 == 0x09C0
    assert type_mask(True) == 2048


def test_identity_frame_is_the_axis_swap():
    frame = LocalFrame.identity(_home())
    assert frame.enu_to_ned([[1.0, 2.0, 3.0]]).tolist() == [[2.0, 1.0, -3.0]]
    assert frame.vectors_to_ned([[0.5, -1.0, 2.0]]).tolist() == [[-1.0, 0.5, -2.0]]


def _home():
    from uavgso.spec import Home

    return Home(lat_deg=47.397742, lon_deg=8.545594, alt_amsl_m=488.0)


def test_vehicle_frame_offsets_by_origin_and_home_altitude():
    import pymap3d

    home = _home()
    origin = GeoPoint(47.3975, 8.5452, 490.0)
    vehicle_home = GeoPoint(47.3977, 8.5455, 488.3)
    frame = frame_from_vehicle(home, origin, vehicle_home)
    # plan home on the ground: north/east of the origin by geodesy, down = origin alt - vehicle home alt
    n, e, _ = pymap3d.geodetic2ned(home.lat_deg, home.lon_deg, home.alt_amsl_m, origin.lat_deg, origin.lon_deg,
                                   home.alt_amsl_m)
    assert frame.enu_to_ned([0.0, 0.0, 0.0])[0] == pytest.approx([n, e, 1.7], abs=1e-6)
    # 3 m above plan home = 3 m above the vehicle's home altitude
    assert frame.enu_to_ned([0.0, 0.0, 3.0])[0, 2] == pytest.approx(1.7 - 3.0)
    pts = np.array([[0.0, 0.0, 0.0], [10.0, 20.0, 5.0], [-300.0, 450.0, 2.0]])
    assert np.abs(frame.ned_to_enu(frame.enu_to_ned(pts)) - pts).max() < 1e-5  # micrometres at 500 m


def test_here_frame_puts_the_start_at_the_vehicle():
    frame = frame_from_here(_home(), [0.0, -4.0, 0.0], [1.5, 2.5, 0.2])
    assert frame.enu_to_ned([[0.0, -4.0, 0.0]])[0].tolist() == pytest.approx([1.5, 2.5, 0.2])
    assert frame.enu_to_ned([[1.0, -4.0, 2.0]])[0].tolist() == pytest.approx([1.5, 3.5, -1.8])


def test_yaw_conversion():
    # east, north, west, south
    assert yaw_enu_to_ned_deg([0.0, math.pi / 2, math.pi, -math.pi / 2]).tolist() == pytest.approx([90.0, 0.0, -90.0, 180.0])


def test_setpoints_back_in_enu_are_the_trajectory_samples(planned, map1):
    frame = frame_from_vehicle(map1.home, GeoPoint(47.3976, 8.5453, 489.5), GeoPoint(47.39774, 8.54559, 488.0))
    series = sample_setpoints(planned.trajectory, frame, 20.0)
    t, pos, vel, _ = planned.trajectory.sample(20.0)
    enu, enu_vel = series_to_enu(series, frame)
    assert np.abs(enu - pos).max() < 1e-6 and np.abs(enu_vel - vel).max() < 1e-12
    assert np.allclose(series.t_s, t - t[0]) and series.t_s[-1] == pytest.approx(planned.trajectory.duration_s)
    assert series.acceleration_ned_m_s2 is None
    assert planned.problem.world.points_free(enu).all()
    with_acc = sample_setpoints(planned.trajectory, frame, 50.0, acceleration=True)
    assert with_acc.acceleration_ned_m_s2.shape == (len(with_acc), 3)
    assert len(with_acc) == len(planned.trajectory.sample(50.0)[0])


def test_path_yaw_follows_the_velocity_and_holds_when_slow():
    vel = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.1, 0.0, 0.0], [0.0, -1.0, 0.0]])
    assert path_yaw_deg(vel).tolist() == pytest.approx([0.0, 0.0, 45.0, 45.0, -90.0])
    assert path_yaw_deg(vel[:1], initial_deg=30.0).tolist() == [30.0]


def test_fixed_yaw(planned):
    series = sample_setpoints(planned.trajectory, LocalFrame.identity(_home()), 10.0, yaw=270.0)
    assert set(series.yaw_deg.tolist()) == {-90.0}
    with pytest.raises(ValueError):
        sample_setpoints(planned.trajectory, LocalFrame.identity(_home()), 10.0, yaw="north")


def test_rest_to_rest_lead_in_stays_within_limits():
    traj = rest_to_rest([0.0, 0.0, 2.5], [0.0, -3.0, 1.0], 2.0, 2.0)
    t, pos, vel, acc = traj.sample(200.0)
    assert pos[0].tolist() == [0.0, 0.0, 2.5] and pos[-1] == pytest.approx([0.0, -3.0, 1.0])
    assert np.linalg.norm(vel, axis=1).max() <= 2.0 + 1e-9 and np.linalg.norm(acc, axis=1).max() <= 2.0 + 1e-6
    assert np.abs(vel[[0, -1]]).max() < 1e-9


class FakeClock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now

    def sleep(self, s: float) -> None:
        self.now += s


def test_scheduler_keeps_absolute_deadlines_in_vehicle_time():
    clock = FakeClock()
    sched = RateScheduler(20.0, time_scale=5.0, clock=clock, sleep=clock.sleep)
    assert sched.period_s == pytest.approx(0.01)  # 20 Hz of a 5x clock = 100 Hz wall
    sched.start()
    ticks = [sched.wait() for _ in range(5)]
    assert ticks == [0, 1, 2, 3, 4] and clock.now == pytest.approx(100.04)
    clock.now += 0.0162  # the caller worked 16 ms: the next tick is 6 ms late (> half a period), none missed
    assert sched.wait() == 5 and sched.stats.late == 1 and sched.stats.skipped == 0
    clock.now += 0.035  # a stall of 3.5 periods: jump to the tick due now instead of a burst
    assert sched.wait() == 9 and sched.stats.skipped == 3
    assert sched.wait() == 10 and clock.now == pytest.approx(100.10)
    assert sched.stats.ticks == 8
    with pytest.raises(ValueError):
        RateScheduler(0.0)


# ------------------------------------------------------------------------------------------- correction

def test_correction_adds_the_proportional_part_to_the_integral_and_bounds_the_sum():
    corr = TrackingCorrection(CorrectionOptions(gain_per_s=0.5, proportional=1.0, limit_m=0.5))
    corr.update([0.2, 0.0, 0.0], 0.0)  # first update: no time has passed, so only the proportional part
    assert corr.offset == pytest.approx([0.2, 0.0, 0.0])
    corr.update([0.2, 0.0, 0.0], 0.1)  # integral 0.5 * 0.1 * 0.2 = 0.01
    assert corr.offset == pytest.approx([0.21, 0.0, 0.0])
    corr.update([0.0, 0.0, 0.0], 0.2)  # the error is gone: the integral stays, the proportional part goes
    assert corr.offset == pytest.approx([0.01, 0.0, 0.0])
    corr.update([0.0, 3.0, 0.0], 0.3)
    assert np.linalg.norm(corr.offset) == pytest.approx(0.5)  # bounded
    corr.update(None, 0.4)  # no fresh position: only the (decaying) integral is left
    assert np.linalg.norm(corr.offset) < 0.2


def test_correction_options_refuse_negative_or_infinite_gains():
    for bad in ({"proportional": -1.0}, {"gain_per_s": math.inf}, {"limit_m": math.nan}):
        with pytest.raises(ValueError):
            CorrectionOptions(**bad)


# ------------------------------------------------------------------------------------------- frame from home

def test_frame_from_home_ties_the_geodetic_home_to_its_local_position():
    from uavgso.geo import enu_to_geodetic
    from uavgso.spec import Home

    plan_home = Home(lat_deg=47.397742, lon_deg=8.545594, alt_amsl_m=488.0)
    lat, lon, _ = enu_to_geodetic(np.array([[3.0, -2.0, 0.0]]), plan_home)  # the vehicle's home, 3 m E, 2 m S
    frame = frame_from_home(plan_home, GeoPoint(float(lat[0]), float(lon[0]), 490.0), (10.0, 20.0, -1.5))
    # the vehicle's home (local NED 10, 20, -1.5) is plan point (3, -2, 0); 2 m above it is (3, -2, 2)
    assert frame.enu_to_ned([3.0, -2.0, 2.0])[0] == pytest.approx([10.0, 20.0, -3.5], abs=1e-6)
    assert frame.ned_to_enu([[10.0, 20.0, -1.5]])[0] == pytest.approx([3.0, -2.0, 0.0], abs=1e-6)
    with pytest.raises(ValueError):
        frame_from_home(plan_home, GeoPoint(float(lat[0]), float(lon[0]), 490.0), (math.nan, 0.0, 0.0))
