"""Flight quality per mission: the flown polyline against the grid path and an any-angle reference, the
``smooth`` trajectory against time-optimal profiles at the same limits, and the planning time.

For each mission (the paper's maps 1-3, seed 0 of the generated scenarios, the 200 m x 200 m x 50 m map at
1 m with a 1 m margin):

- lengths: Algorithm 4's waypoint polyline of the planner's grid path, the flown polyline
  (``uavgso.flightpath``, ``flight.path: shortest``), and OMPL's BIT* given ``--bit-seconds`` then
  simplified (median of ``--bit-runs`` runs; OMPL is seeded once, before the first), searching the same
  inflated obstacles with the same exact segment test (the compiled one of ``uavgso.collide``) as its motion
  validator;
- times: the planner's, the flight path stage's (any-angle searches and shortening), and the trajectory's;
- the smooth trajectory's duration against (a) ruckig rest-to-rest: one time-optimal jerk-limited profile per
  leg of the same flown polyline, stopping at every waypoint, at the same speed (travel speed, climb and
  descent along the leg), acceleration and jerk; and (b) toppra's time-optimal non-stop parametrisation of the
  trajectory's own geometric curve (its dense samples, as a cubic spline in arc length) at the same travel,
  climb and descent speeds and acceleration (no jerk limit: toppra has none; the acceleration norm as 200
  half-spaces around the sphere, which allow up to 1 % more, so toppra's time is a lower bound);
- the certificate: the exact maxima of speed, acceleration, jerk, climb and descent, and the minimum
  clearance to the raw obstacles.

    python benchmarks/bench_flight.py                       # every mission, markdown table on stdout
    python benchmarks/bench_flight.py --missions map1 map2 --bit-runs 1 --bit-seconds 2
    python benchmarks/bench_flight.py --bit-runs 0 --jerk 8   # trajectories only, at another jerk limit

OMPL, ruckig and toppra are the ``bench`` extra: ``pip install 'uavgso[bench]'``.
"""

from __future__ import annotations

import argparse
import statistics
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from uavgso.collide import Obstacles, segment_free
from uavgso.flightpath import flight_path
from uavgso.geometry import World
from uavgso.pipeline import problem_for, solve
from uavgso.scenarios import generate
from uavgso.shorten import polyline_length
from uavgso.spec import MissionSpec, VehicleSpec
from uavgso.mission_file import load_mission
from uavgso.trajectory import Trajectory, plan_trajectory
from uavgso.waypoints import extract_waypoints

MISSIONS = Path(__file__).resolve().parents[1] / "missions"
DEFAULT_MISSIONS = ["map1", "map2", "map3", "forest-0", "urban-0", "narrow-0", "bugtrap-0", "large-0-m1",
                    "flight/map1", "flight/map2", "flight/map3"]


def mission(name: str) -> MissionSpec:
    """A shipped mission (``map1``, ``flight/map1``), a scenario (``forest-0``: name-seed) or one with a margin
    (``large-0-m1``)."""
    if (MISSIONS / f"{name}.yaml").exists():
        return load_mission(MISSIONS / f"{name}.yaml")
    base, _, margin = name.partition("-m")
    scenario, _, seed = base.rpartition("-")
    spec = generate(scenario, int(seed))
    return spec.model_copy(update={"safety_margin_m": float(margin), "name": name}) if margin else spec


def bitstar_length(world: World, start, goal, seconds: float, seed: int) -> float | None:
    """OMPL BIT* (path length objective) for ``seconds``, then simplified; None without an exact solution."""
    pts = bitstar_route(world, start, goal, seconds, seed)
    return None if pts is None else polyline_length(pts)


def bitstar_route(world: World, start, goal, seconds: float, seed: int) -> np.ndarray | None:
    """BIT*'s simplified route (its points, free by ``World.path_free``), or None (bitstar_length)."""
    from ompl import base as ob, geometric as og, util as ou

    ou.setLogLevel(ou.LogLevel.LOG_ERROR)
    if seed == 0:  # OMPL takes a seed only before its first sample, so runs after the first are not repeatable
        ou.RNG.setSeed(1)
    kernel = Obstacles.from_world(world).kernel
    space = ob.RealVectorStateSpace(3)
    bounds = ob.RealVectorBounds(3)
    for i in range(3):
        bounds.setLow(i, float(world.bounds_lo[i]))
        bounds.setHigh(i, float(world.bounds_hi[i]) if world.bounds_hi[i] > world.bounds_lo[i] else
                       float(world.bounds_lo[i]) + 1e-9)
    space.setBounds(bounds)
    setup = og.SimpleSetup(space)
    info = setup.getSpaceInformation()
    setup.setStateValidityChecker(lambda s: bool(segment_free(s[0], s[1], s[2], s[0], s[1], s[2], kernel)))

    class Exact(ob.MotionValidator):
        def checkMotion(self, s1, s2, *rest):  # noqa: N802 - OMPL's name
            return bool(segment_free(s1[0], s1[1], s1[2], s2[0], s2[1], s2[2], kernel))

    validator = Exact(info)
    info.setMotionValidator(validator)
    a, b = space.allocState(), space.allocState()
    for i in range(3):
        a[i], b[i] = float(start[i]), float(goal[i])
    setup.setStartAndGoalStates(a, b)
    setup.setOptimizationObjective(ob.PathLengthOptimizationObjective(info))
    setup.setPlanner(og.BITstar(info))
    setup.solve(seconds)
    if not setup.haveExactSolutionPath():
        return None
    setup.simplifySolution(1.0)
    path = setup.getSolutionPath()
    pts = np.array([[path.getState(i)[k] for k in range(3)] for i in range(path.getStateCount())])
    return pts if world.path_free(pts) else None


def leg_speed(u: np.ndarray, vehicle: VehicleSpec) -> float:
    """Travel speed along a unit direction within the climb and descent speeds."""
    v = vehicle.cruise_speed_m_s
    if u[2] > 1e-12:
        v = min(v, vehicle.max_climb_m_s / u[2])
    elif u[2] < -1e-12:
        v = min(v, vehicle.max_descent_m_s / -u[2])
    return v


def ruckig_rest_to_rest(points: np.ndarray, vehicle: VehicleSpec) -> float:
    """Sum over the legs of ruckig's time-optimal jerk-limited profile from rest to rest along each leg."""
    from ruckig import InputParameter, Ruckig, Trajectory as RuckigTrajectory

    total = 0.0
    for a, b in zip(points[:-1], points[1:]):
        length = float(np.linalg.norm(b - a))
        if length < 1e-9:
            continue
        inp = InputParameter(1)
        inp.current_position, inp.target_position = [0.0], [length]
        inp.max_velocity = [leg_speed((b - a) / length, vehicle)]
        inp.max_acceleration, inp.max_jerk = [vehicle.max_accel_m_s2], [vehicle.max_jerk_m_s3]
        traj = RuckigTrajectory(1)
        Ruckig(1).calculate(inp, traj)
        total += traj.duration
    return total


def _sphere(n: int) -> np.ndarray:
    """n unit vectors spread over the sphere (Fibonacci lattice)."""
    k = np.arange(n) + 0.5
    z = 1.0 - 2.0 * k / n
    phi = np.pi * (1.0 + 5.0**0.5) * k
    r = np.sqrt(1.0 - z * z)
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), z])


def toppra_nonstop(traj: Trajectory, vehicle: VehicleSpec, spacing_m: float = 0.02) -> float:
    """toppra's time-optimal parametrisation of the trajectory's own curve (see the module docstring)."""
    import toppra as ta
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    ta.setup_logging("WARNING")
    t = np.linspace(0.0, traj.duration_s, int(traj.duration_s * 200) + 2)
    pos = traj.evaluate(t)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pos, axis=0), axis=1))])
    keep = np.concatenate([[True], np.diff(s) > 1e-6])
    s, pos = s[keep], pos[keep]
    n = max(int(s[-1] / spacing_m), 2)
    grid = np.linspace(0.0, s[-1], n + 1)
    path = ta.SplineInterpolator(s, np.column_stack([pos, s]))
    big = 1e3
    velocity = constraint.JointVelocityConstraint(np.array(
        [[-big, big], [-big, big], [-vehicle.max_descent_m_s, vehicle.max_climb_m_s],
         [-vehicle.cruise_speed_m_s, vehicle.cruise_speed_m_s]]))
    dirs = _sphere(200)
    accel = constraint.SecondOrderConstraint(
        lambda q, qd, qdd: np.asarray(qdd)[..., :3], lambda q: dirs,
        lambda q: np.full(len(dirs), vehicle.max_accel_m_s2), dof=4)
    instance = algo.TOPPRA([velocity, accel], path, gridpoints=grid, parametrizer="ParametrizeConstAccel")
    result = instance.compute_trajectory(0, 0)
    if result is None:
        raise RuntimeError("toppra found no parametrisation")
    return float(result.duration)


@dataclass
class Row:
    name: str
    grid_m: float
    wp_m: float
    flown_m: float
    bit_m: float | None
    planner_s: float
    mgso_s: float
    flight_path_s: float
    traj_s: float
    duration_s: float
    rest_s: float
    toppra_s: float | None
    traj: Trajectory


def measure(name: str, planner: str, bit_seconds: float, bit_runs: int, jerk: float | None = None) -> Row:
    spec = mission(name)
    if jerk is not None:
        spec = spec.model_copy(update={"vehicle": spec.vehicle.model_copy(update={"max_jerk_m_s3": jerk})})
    problem = problem_for(spec, planner)
    result = solve(spec, planner, None, problem)
    mgso_s = solve(spec, "mgso", None, problem_for(spec, "mgso")).elapsed_s
    fp = flight_path(spec, problem, result)
    started = time.perf_counter()
    traj = plan_trajectory(fp.points, problem.world, spec.vehicle, mode="smooth")
    traj_s = time.perf_counter() - started
    bits = [bitstar_length(problem.world, problem.start, problem.goal, bit_seconds, seed) for seed in range(bit_runs)]
    found = [b for b in bits if b is not None]
    grid_wp = extract_waypoints(result.path, problem.world, start=problem.start, goal=problem.goal)
    return Row(name, result.cost.length_m, polyline_length(grid_wp), fp.length_m,
               statistics.median(found) if found else None, result.elapsed_s, mgso_s, fp.elapsed_s, traj_s,
               traj.duration_s, ruckig_rest_to_rest(fp.points, spec.vehicle), toppra_nonstop(traj, spec.vehicle),
               traj)


def _f(x: float | None, fmt: str = ".2f") -> str:
    return "-" if x is None else format(x, fmt)


def tables(rows: list[Row], planner: str, bit_seconds: float, bit_runs: int) -> str:
    out = [f"| mission | grid path (`{planner}`) | Algorithm 4 waypoints | flown polyline | OMPL BIT* {bit_seconds:g} s, "
           f"simplified (median of {bit_runs}) | flown / BIT* | `{planner}` s | `mgso` s | flight path s | "
           "`mgso` + flight path s |",
           "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        ratio = r.flown_m / r.bit_m if r.bit_m else None
        out.append(f"| {r.name} | {r.grid_m:.2f} m | {r.wp_m:.2f} m | {r.flown_m:.2f} m | {_f(r.bit_m)} m | "
                   f"{_f(ratio, '.3f')} | {r.planner_s:.3f} | {r.mgso_s:.3f} | {r.flight_path_s:.3f} | "
                   f"{r.mgso_s + r.flight_path_s:.3f} |")
    out += ["", "| mission | smooth trajectory | ruckig rest-to-rest | smooth / rest-to-rest | toppra non-stop, own curve "
            "| smooth / toppra | build s | max speed / accel / jerk | max climb / descent | min clearance | stops |",
            "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        rep = r.traj.report
        out.append(f"| {r.name} | {r.duration_s:.2f} s | {r.rest_s:.2f} s | {r.duration_s / r.rest_s:.3f} | "
                   f"{_f(r.toppra_s)} s | {_f(r.duration_s / r.toppra_s if r.toppra_s else None, '.3f')} | "
                   f"{r.traj_s:.2f} | {rep.max_speed_m_s:.2f} / {rep.max_accel_m_s2:.2f} / {rep.max_jerk_m_s3:.2f} | "
                   f"{rep.max_climb_m_s:.2f} / {rep.max_descent_m_s:.2f} | {rep.min_clearance_m:.3f} m | "
                   f"{rep.rest_waypoints} |")
    return "\n".join(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--missions", nargs="+", default=DEFAULT_MISSIONS)
    ap.add_argument("--planner", default="optimal", help="grid planner (default optimal, as in issue 10's table)")
    ap.add_argument("--bit-seconds", type=float, default=5.0)
    ap.add_argument("--bit-runs", type=int, default=3)
    ap.add_argument("--jerk", type=float, help="every vehicle's max_jerk_m_s3 instead of the mission's")
    args = ap.parse_args()
    measure("map1", args.planner, 0.1, 0)  # compile the kernels before timing anything
    rows = []
    for name in args.missions:
        rows.append(measure(name, args.planner, args.bit_seconds, args.bit_runs, args.jerk))
        r = rows[-1]
        print(f"# {name}: flown {r.flown_m:.2f} m, BIT* {_f(r.bit_m)} m, smooth {r.duration_s:.2f} s, rest-to-rest "
              f"{r.rest_s:.2f} s, toppra {_f(r.toppra_s)} s", flush=True)
    print(tables(rows, args.planner, args.bit_seconds, args.bit_runs))


if __name__ == "__main__":
    main()
