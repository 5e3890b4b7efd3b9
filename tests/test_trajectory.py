"""Quintic trajectories: interpolation, continuity, limits, clearance repair and the report.

Every property is checked independently of the planner's own sampling: the curve is re-sampled here at
2 kHz through the public ``Trajectory.evaluate``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.interpolate import BPoly

from test_waypoints import small_world, staircase_path
from uavgso.errors import PlanningError
from uavgso.geometry import World
from uavgso.problem import build_problem
from uavgso.spec import VehicleSpec
from uavgso.mission_file import load_mission
from uavgso.trajectory import (REST_PEAK_ACCEL, REST_PEAK_SPEED, Trajectory, plan_trajectory,
                               sample_times)
from uavgso.waypoints import extract_waypoints

MISSIONS = Path(__file__).resolve().parents[1] / "missions"
VEHICLE = VehicleSpec(cruise_speed_m_s=2.0, max_speed_m_s=3.0, max_accel_m_s2=2.0)
RATE_HZ = 2000.0

# An L-shaped corridor 0.2 m wide: the blended corner swings out of it.
L_CORRIDOR = [{"type": "box", "min": [0, 0, 0], "max": [10, 0.9, 2]},
              {"type": "box", "min": [8.1, 0, 0], "max": [10, 10, 2]},
              {"type": "box", "min": [0, 1.1, 0], "max": [7.9, 10, 2]}]
L_WAYPOINTS = np.array([[0.5, 1, 1], [8, 1, 1], [8, 9, 1]], float)


def dense(traj: Trajectory) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    return traj.sample(RATE_HZ)


def assert_collision_free(traj: Trajectory, world: World) -> None:
    _, p, _, _ = dense(traj)
    assert np.all(world.points_free(p))
    assert np.all(world.segments_free(p[:-1], p[1:]))


def assert_within_limits(traj: Trajectory, vehicle: VehicleSpec) -> None:
    _, _, v, a = dense(traj)
    assert np.max(np.linalg.norm(v, axis=1)) <= vehicle.max_speed_m_s
    assert np.max(np.linalg.norm(a, axis=1)) <= vehicle.max_accel_m_s2
    assert traj.report.max_speed_m_s <= vehicle.max_speed_m_s
    assert traj.report.max_accel_m_s2 <= vehicle.max_accel_m_s2
    # the exact maxima bound the sampled ones and are attained up to sampling
    assert np.max(np.linalg.norm(v, axis=1)) <= traj.report.max_speed_m_s + 1e-9
    assert np.max(np.linalg.norm(a, axis=1)) <= traj.report.max_accel_m_s2 + 1e-9
    assert np.max(np.linalg.norm(a, axis=1)) >= traj.report.max_accel_m_s2 - 1e-3


def distance_to_polyline(p: np.ndarray, poly: np.ndarray) -> np.ndarray:
    a, b = poly[:-1], poly[1:]
    d = b - a
    t = np.einsum("mkx,kx->mk", p[:, None, :] - a[None], d) / np.einsum("kx,kx->k", d, d)
    q = a[None] + np.clip(t, 0, 1)[..., None] * d[None]
    return np.min(np.linalg.norm(p[:, None, :] - q, axis=2), axis=1)


@pytest.fixture(scope="module", params=["map1", "map2", "map3"])
def map_case(request):
    spec = load_mission(MISSIONS / f"{request.param}.yaml")
    problem = build_problem(spec)
    path = staircase_path(problem, np.random.default_rng(7))
    wp = extract_waypoints(path, problem.world, start=problem.start, goal=problem.goal)
    return problem.world, spec.vehicle, wp


def test_control_points_match_bpoly_from_derivatives():
    rng = np.random.default_rng(0)
    t = np.cumsum(rng.uniform(0.5, 2.0, 5))
    p, v, a = rng.normal(size=(3, 5, 3))
    ours = Trajectory.from_knots(t, p, v, a)
    ref = [BPoly.from_derivatives(t, np.stack([p[:, k], v[:, k], a[:, k]], axis=1)) for k in range(3)]
    tt = np.linspace(t[0], t[-1], 301)
    for nu in range(4):
        expected = np.column_stack([r.derivative(nu)(tt) if nu else r(tt) for r in ref])
        np.testing.assert_allclose(ours.evaluate(tt, nu), expected, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("mode", ["rest", "blend"])
def test_interpolates_waypoints_at_rest_ends_and_is_c2(map_case, mode):
    world, vehicle, wp = map_case
    traj = plan_trajectory(wp, world, vehicle, mode=mode)
    np.testing.assert_allclose(traj.waypoints, wp)
    np.testing.assert_allclose(traj.evaluate(traj.waypoint_times_s), wp, atol=1e-12)
    ends = np.array([0.0, traj.duration_s])
    np.testing.assert_allclose(traj.evaluate(ends), wp[[0, -1]], atol=1e-12)
    for nu in (1, 2):
        np.testing.assert_allclose(traj.evaluate(ends, nu), 0.0, atol=1e-12)
    inner = traj.knots_s[1:-1]
    for nu in (0, 1, 2):
        left, right = traj.evaluate(inner - 1e-9, nu), traj.evaluate(inner + 1e-9, nu)
        np.testing.assert_allclose(left, right, atol=1e-6)
    assert_within_limits(traj, vehicle)
    assert_collision_free(traj, world)


def test_rest_mode_stays_on_the_polyline_with_the_closed_form_timing(map_case):
    world, vehicle, wp = map_case
    traj = plan_trajectory(wp, world, vehicle, mode="rest")
    _, p, _, _ = dense(traj)
    assert np.max(distance_to_polyline(p, wp)) < 1e-9
    length = np.linalg.norm(np.diff(wp, axis=0), axis=1)
    expected = np.maximum(REST_PEAK_SPEED * length / vehicle.cruise_speed_m_s,
                          np.sqrt(REST_PEAK_ACCEL * length / vehicle.max_accel_m_s2))
    np.testing.assert_allclose(np.diff(traj.knots_s), expected, rtol=1e-5)
    np.testing.assert_allclose(traj.knot_vel, 0.0)
    peak_speed = np.max(REST_PEAK_SPEED * length / expected)
    assert traj.report.max_speed_m_s == pytest.approx(peak_speed, rel=1e-5)
    assert traj.report.repairs == 0


def test_blend_is_faster_than_rest_and_keeps_moving_through_waypoints(map_case):
    world, vehicle, wp = map_case
    blend = plan_trajectory(wp, world, vehicle)
    rest = plan_trajectory(wp, world, vehicle, mode="rest")
    assert blend.duration_s < rest.duration_s
    speeds = np.linalg.norm(blend.evaluate(blend.waypoint_times_s[1:-1], 1), axis=1)
    assert np.count_nonzero(speeds > 0.1) >= len(speeds) - blend.report.rest_waypoints


def test_blend_velocity_follows_the_bisector():
    world = small_world([])
    wp = np.array([[1, 1, 1], [6, 1, 1], [6, 6, 1]], float)
    traj = plan_trajectory(wp, world, VEHICLE)
    v = traj.evaluate(traj.waypoint_times_s[1:2], 1)[0]
    np.testing.assert_allclose(v / np.linalg.norm(v), [np.sqrt(0.5), np.sqrt(0.5), 0.0], atol=1e-12)


def test_corner_cut_in_a_narrow_corridor_is_repaired():
    world = small_world(L_CORRIDOR)
    assert world.path_free(L_WAYPOINTS)
    with pytest.raises(PlanningError):
        plan_trajectory(L_WAYPOINTS, world, VEHICLE, repair=False)
    traj = plan_trajectory(L_WAYPOINTS, world, VEHICLE)
    assert traj.report.inserted_knots > 0 and traj.report.rest_waypoints == 0
    np.testing.assert_allclose(traj.waypoints, L_WAYPOINTS)
    assert_collision_free(traj, world)
    assert_within_limits(traj, VEHICLE)
    assert 0.0 < traj.report.min_clearance_m < 0.1
    assert np.max(distance_to_polyline(traj.knot_pos, L_WAYPOINTS)) < 1e-12  # added knots lie on the legs
    assert traj.duration_s < plan_trajectory(L_WAYPOINTS, world, VEHICLE, mode="rest").duration_s
    # without knot insertion, the repair brings the corner to rest instead
    stopped = plan_trajectory(L_WAYPOINTS, world, VEHICLE, insert_rounds=0)
    assert stopped.report.inserted_knots == 0 and stopped.report.rest_waypoints == 1
    np.testing.assert_allclose(stopped.evaluate(stopped.waypoint_times_s[1:2], 1), 0.0, atol=1e-12)
    assert_collision_free(stopped, world)


@pytest.mark.parametrize("box", [{"min": [1, 1.1, 0], "max": [5.9, 6, 2]},  # inside the turn
                                 {"min": [6.1, 0, 0], "max": [8, 0.9, 2]}])  # outside, both walls near
def test_a_box_hugging_the_turn_leaves_a_free_curve(box):
    world = small_world([{"type": "box", **box}])
    wp = np.array([[1, 1, 1], [6, 1, 1], [6, 6, 1]], float)
    traj = plan_trajectory(wp, world, VEHICLE)
    assert_collision_free(traj, world)
    assert_within_limits(traj, VEHICLE)


def test_a_waypoint_on_the_bounds_falls_back_to_rest():
    world = small_world([])
    wp = np.array([[1, 0, 1], [9, 0, 1], [9, 9, 1]], float)  # the corner lies on the face y = 0
    with pytest.raises(PlanningError):
        plan_trajectory(wp, world, VEHICLE, repair=False)
    traj = plan_trajectory(wp, world, VEHICLE)
    assert traj.report.rest_waypoints == 1
    np.testing.assert_allclose(traj.evaluate(traj.waypoint_times_s[1:2], 1), 0.0, atol=1e-12)
    assert_collision_free(traj, world)
    assert traj.report.clearance_to == "bounds" and traj.report.min_clearance_m == 0.0


@pytest.mark.parametrize("mode", ["rest", "blend"])
def test_waypoint_legs_that_collide_cannot_be_flown(mode):
    """Every trajectory through the waypoints must pass them; a blocked leg has no free repair."""
    world = small_world([{"type": "box", "min": [3, 0, 0], "max": [4, 6, 2]}])
    with pytest.raises(PlanningError):
        plan_trajectory(np.array([[1, 1, 1], [6, 1, 1], [6, 8, 1]], float), world, VEHICLE, mode=mode)
    with pytest.raises(PlanningError):
        plan_trajectory(np.array([[1, 1, 1], [1, 1, 3]], float), world, VEHICLE, mode=mode)


def test_limits_hold_for_a_sluggish_vehicle(map_case):
    world, _, wp = map_case
    slow = VehicleSpec(cruise_speed_m_s=1.0, max_speed_m_s=1.2, max_accel_m_s2=0.3)
    traj = plan_trajectory(wp, world, slow)
    assert_within_limits(traj, slow)
    assert_collision_free(traj, world)


def test_report_samples_cover_the_whole_flight(map_case):
    world, vehicle, wp = map_case
    traj = plan_trajectory(wp, world, vehicle)
    rep = traj.report
    s = np.array(rep.samples_10hz)
    assert s.shape[1] == 4
    assert s[0, 0] == 0.0 and s[-1, 0] == pytest.approx(rep.duration_s, abs=1e-12)
    assert np.all(np.diff(s[:, 0]) > 0) and np.all(np.diff(s[:, 0]) <= 0.1 + 1e-12)
    np.testing.assert_allclose(s[:, 1:], traj.evaluate(s[:, 0]))
    np.testing.assert_allclose(s[-1, 1:], wp[-1], atol=1e-12)
    assert rep.max_sample_spacing_m <= 0.02 and rep.max_chord_error_m <= 1e-3
    assert np.isfinite(rep.min_clearance_m) and rep.clearance_to == "obstacles"
    _, p, _, _ = dense(traj)
    assert np.min(world.clearance(p)) >= rep.min_clearance_m - 1e-3
    out = rep.to_json()
    assert set(out) == {"duration_s", "max_speed_m_s", "max_accel_m_s2", "min_clearance_m", "samples"}


def test_sample_times_include_the_final_instant():
    np.testing.assert_allclose(sample_times(0.25, 10.0), [0.0, 0.1, 0.2, 0.25])
    np.testing.assert_allclose(sample_times(0.3, 10.0), [0.0, 0.1, 0.2, 0.3])
    np.testing.assert_allclose(sample_times(0.0, 10.0), [0.0])
    with pytest.raises(ValueError):
        sample_times(1.0, 0.0)


def test_outside_the_time_range_the_vehicle_holds_the_end_points():
    world = small_world([])
    wp = np.array([[1, 1, 1], [4, 2, 1]], float)
    traj = plan_trajectory(wp, world, VEHICLE)
    np.testing.assert_allclose(traj.evaluate([-1.0, traj.duration_s + 1.0]), wp)
    np.testing.assert_allclose(traj.evaluate([-1.0, traj.duration_s + 1.0], 1), 0.0)


def test_a_single_waypoint_gives_a_zero_length_trajectory():
    world = small_world([])
    traj = plan_trajectory(np.array([[1, 1, 1], [1, 1, 1]], float), world, VEHICLE)
    assert traj.duration_s == 0.0
    assert traj.report.samples_10hz == [[0.0, 1.0, 1.0, 1.0]]
    t, p, v, _ = traj.sample(10.0)
    np.testing.assert_allclose(p, [[1, 1, 1]])
    np.testing.assert_allclose(v, 0.0)


def test_bad_arguments_are_rejected():
    world = small_world([])
    wp = np.array([[1, 1, 1], [4, 2, 1]], float)
    with pytest.raises(ValueError):
        plan_trajectory(wp, world, VEHICLE, mode="spline")
    with pytest.raises(ValueError):
        plan_trajectory(wp, world, VEHICLE, speed_m_s=5.0)
    with pytest.raises(ValueError):
        plan_trajectory(wp[:, :2], world, VEHICLE)
