"""The smooth trajectory: through the flight path without stopping, within every limit (speed, climb and
descent, acceleration, jerk), continuous in position, velocity and acceleration, clear of the inflated
obstacles; and its time law, exact where the optimum is known.

Every property is checked independently of the planner's own certificate: the curve is re-sampled here at
2 kHz through the public ``Trajectory.evaluate``.
"""

from __future__ import annotations

import numpy as np
import pytest

from conftest import MISSIONS
from test_trajectory import L_CORRIDOR, L_WAYPOINTS, assert_collision_free, dense
from test_waypoints import small_world
from uavgso.errors import PlanningError
from uavgso.flightpath import flight_path
from uavgso.pipeline import problem_for, solve
from uavgso.spec import VehicleSpec
from uavgso.mission_file import load_mission
from uavgso.timelaw import Tables, plan_motion
from uavgso.trajectory import plan_trajectory

VEHICLE = VehicleSpec(cruise_speed_m_s=2.0, max_speed_m_s=3.0, max_accel_m_s2=2.0)  # jerk 4, climb 3, descent 1.5


@pytest.fixture(scope="module", params=["map1", "map2", "map3"])
def flown(request):
    spec = load_mission(MISSIONS / f"{request.param}.yaml")
    problem = problem_for(spec, "optimal")
    fp = flight_path(spec, problem, solve(spec, "optimal", None, problem))
    return problem.world, spec.vehicle, fp.points, plan_trajectory(fp.points, problem.world, spec.vehicle,
                                                                  mode="smooth")


def assert_within_every_limit(traj, vehicle: VehicleSpec) -> None:
    t, _, v, a = dense(traj)
    j = traj.evaluate(t, 3)
    speed, acc, jerk = (np.linalg.norm(x, axis=1) for x in (v, a, j))
    assert np.max(speed) <= vehicle.max_speed_m_s and np.max(speed) <= vehicle.cruise_speed_m_s + 1e-9
    assert np.max(acc) <= vehicle.max_accel_m_s2
    assert np.max(jerk) <= vehicle.max_jerk_m_s3 * (1 + 1e-9)
    assert np.max(v[:, 2]) <= vehicle.max_climb_m_s and -np.min(v[:, 2]) <= vehicle.max_descent_m_s
    rep = traj.report
    assert rep.within_limits and rep.certified_limits == ("speed", "accel", "jerk", "climb", "descent")
    # the certificate's exact maxima bound the samples and are attained up to sampling
    for sampled, exact in ((speed, rep.max_speed_m_s), (acc, rep.max_accel_m_s2), (jerk, rep.max_jerk_m_s3)):
        assert exact - 1e-3 * max(exact, 1.0) <= np.max(sampled) <= exact + 1e-9
    assert np.max(v[:, 2]) <= rep.max_climb_m_s + 1e-9 and -np.min(v[:, 2]) <= rep.max_descent_m_s + 1e-9


def test_within_every_limit(flown):
    _, vehicle, _, traj = flown
    assert_within_every_limit(traj, vehicle)


def test_clear_of_the_inflated_obstacles(flown):
    world, _, _, traj = flown
    assert_collision_free(traj, world)
    _, p, _, _ = dense(traj)
    assert np.min(world.clearance(p)) >= traj.report.min_clearance_m - 1e-3


def test_continuous_from_rest_to_rest_and_never_stopping(flown):
    _, _, wp, traj = flown
    ends = np.array([0.0, traj.duration_s])
    np.testing.assert_allclose(traj.evaluate(ends), wp[[0, -1]], atol=1e-9)
    for nu in (1, 2):
        np.testing.assert_allclose(traj.evaluate(ends, nu), 0.0, atol=1e-9)
    inner = traj.knots_s[1:-1]
    for nu in (0, 1, 2):
        np.testing.assert_allclose(traj.evaluate(inner - 1e-9, nu), traj.evaluate(inner + 1e-9, nu), atol=1e-6)
    t, _, v, _ = dense(traj)
    moving = (t > 0.3) & (t < traj.duration_s - 0.3)  # (from rest, jerk 4: 0.18 m/s after 0.3 s)
    assert np.min(np.linalg.norm(v[moving], axis=1)) > 0.1  # non-stop
    assert traj.report.stops == 0 and traj.report.rest_waypoints == 0


def test_it_carries_its_route_and_passes_near_every_waypoint_in_order(flown):
    _, _, wp, traj = flown
    np.testing.assert_array_equal(traj.waypoints, wp)
    times = traj.waypoint_times_s
    assert times[0] == 0.0 and times[-1] == pytest.approx(traj.duration_s)
    assert np.all(np.diff(times) > 0)
    near = np.linalg.norm(traj.evaluate(times) - wp, axis=1)
    assert np.max(near) < 1.0  # corners are rounded inside, within the standoff and the free room


def test_faster_than_the_other_modes(flown):
    world, vehicle, wp, traj = flown
    assert traj.duration_s < plan_trajectory(wp, world, vehicle, mode="blend").duration_s
    assert traj.duration_s < plan_trajectory(wp, world, vehicle, mode="paper").duration_s


def test_the_time_law_on_a_straight_line_is_the_jerk_limited_optimum():
    # rest to rest over 30 m at v 2, a 2, j 4: ramps v/a + a/j = 1.5 s each, covering 1.5 m each
    n = 3001
    tables = Tables(30.0 / (n - 1), np.full(n, 2.0), np.zeros(n), np.zeros(n), np.zeros(n))
    motion = plan_motion(30.0, tables, 2.0, 4.0)
    assert motion.t[-1] == pytest.approx(2 * 1.5 + (30.0 - 2 * 1.5) / 2.0, rel=2e-4)
    assert motion.s[-1] == pytest.approx(30.0, abs=1e-12) and motion.v[-1] == 0.0 and motion.a[-1] == 0.0
    assert motion.stops == 0
    jerk = np.diff(motion.a) / np.diff(motion.t)
    tol = 1 + 1e-9  # (the table's limits are held to within 1e-9 of themselves, and rounding)
    assert np.max(motion.v) <= 2.0 * tol and np.max(np.abs(motion.a)) <= 2.0 * tol and np.max(np.abs(jerk)) <= 4.0 * tol
    # too short to reach the speed: v peaks at (j d^2 / 4)^(1/3)... the accel limit is not reached either
    short = plan_motion(0.05, Tables(0.05 / 100, np.full(101, 2.0), *np.zeros((3, 101))), 2.0, 4.0)
    assert short.t[-1] == pytest.approx(4 * (0.05 / (2 * 4.0)) ** (1 / 3), rel=2e-3)


def test_a_narrow_corner_is_rounded_within_it_or_flown_at_rest():
    world = small_world(L_CORRIDOR)
    traj = plan_trajectory(L_WAYPOINTS, world, VEHICLE, mode="smooth")
    assert_collision_free(traj, world)
    assert_within_every_limit(traj, VEHICLE)
    # the corner's rounding shrank to fit the 0.2 m corridor, or, where crawling round it is slower, it stops
    assert traj.report.inserted_knots > 0 or traj.report.stops == 1
    assert traj.duration_s < plan_trajectory(L_WAYPOINTS, world, VEHICLE, mode="paper").duration_s
    with pytest.raises(PlanningError):
        plan_trajectory(L_WAYPOINTS, world, VEHICLE, mode="smooth", repair=False)


def test_climbs_and_descents_keep_their_own_limits():
    world = small_world([], hi=(10, 10, 10))
    wp = np.array([[1, 1, 1], [1, 1, 9], [8, 8, 9], [8, 8, 1]], float)  # up 8 m, across, down 8 m
    slow_down = VEHICLE.model_copy(update={"max_climb_m_s": 1.0, "max_descent_m_s": 0.5})
    traj = plan_trajectory(wp, world, slow_down, mode="smooth")
    assert_within_every_limit(traj, slow_down)
    assert traj.report.max_climb_m_s == pytest.approx(1.0, rel=0.02)
    assert traj.report.max_descent_m_s == pytest.approx(0.5, rel=0.02)


def test_report_json_adds_the_certificate():
    traj = plan_trajectory(L_WAYPOINTS[:2], small_world([]), VEHICLE, mode="smooth")
    details = traj.report.details_json()
    assert details["mode"] == "smooth" and details["within_limits"] is True
    assert set(details["limits"]) == {"speed_m_s", "accel_m_s2", "jerk_m_s3", "climb_m_s", "descent_m_s"}
    assert details["limits"]["jerk_m_s3"] == VEHICLE.max_jerk_m_s3
    assert set(traj.report.to_json()) == {"duration_s", "max_speed_m_s", "max_accel_m_s2", "min_clearance_m",
                                          "samples"}


def test_paper_is_the_rest_mode():
    world = small_world([])
    wp = np.array([[1, 1, 1], [6, 1, 1], [6, 6, 1]], float)
    paper, rest = (plan_trajectory(wp, world, VEHICLE, mode=m) for m in ("paper", "rest"))
    assert paper.mode == rest.mode == "rest"
    np.testing.assert_array_equal(paper.knots_s, rest.knots_s)
