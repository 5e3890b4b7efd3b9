"""Waypoints and trajectories on the paper's maps, from random shortest-path staircases (grid step 0.25).

For each map and seed: grid path points -> turn points -> waypoints, then the rest and blend trajectories:
duration, peak speed and acceleration against the limits, minimum clearance, repairs and build times.
A second table inflates the obstacles by 0.25 m and flies at the maximum speed, where repairs occur.

    python benchmarks/bench_trajectory.py [--seeds 3] [--maps map1 map2 map3]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from uavgso.planners.dijkstra import DijkstraPlanner, Params as DijkstraParams
from uavgso.problem import PlanningProblem, build_problem
from uavgso.mission_file import load_mission
from uavgso.trajectory import plan_trajectory
from uavgso.waypoints import extract_waypoints, turn_points

MISSIONS = Path(__file__).resolve().parents[1] / "missions"


def staircase_path(problem: PlanningProblem, rng: np.random.Generator) -> np.ndarray:
    """A random shortest 6-connected grid path start -> goal (ties broken at random: a staircase)."""
    return DijkstraPlanner(DijkstraParams(tie_break="random")).solve(problem, rng).path


def polyline_length(p: np.ndarray) -> float:
    return float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1)))


def run(maps: list[str], seeds: int, margin_m: float | None, speed_m_s: float | None) -> list[float]:
    """Print one table; return the rest/blend duration ratios."""
    head = (f"{'map':5} {'seed':>4} {'path':>5} {'turns':>5} {'wps':>4} {'len_m':>6} {'wp_ms':>6} | {'mode':5} "
            f"{'knots':>5} {'dur_s':>6} {'vmax':>5}/{'lim':<4} {'amax':>5}/{'lim':<4} {'clear_m':>7} "
            f"{'ins':>3} {'rst':>3} {'ms':>6}")
    print(head)
    print("-" * len(head))
    speedups = []
    for name in maps:
        spec = load_mission(MISSIONS / f"{name}.yaml")
        if margin_m is not None:
            spec = spec.model_copy(update={"safety_margin_m": margin_m})
        problem = build_problem(spec)
        veh = spec.vehicle
        for seed in range(seeds):
            path = staircase_path(problem, np.random.default_rng(seed))
            t0 = time.perf_counter()
            wp = extract_waypoints(path, problem.world, start=problem.start, goal=problem.goal)
            wp_ms = 1e3 * (time.perf_counter() - t0)
            durations = {}
            for mode in ("rest", "blend"):
                t0 = time.perf_counter()
                traj = plan_trajectory(wp, problem.world, veh, mode=mode, speed_m_s=speed_m_s)
                ms = 1e3 * (time.perf_counter() - t0)
                r = traj.report
                durations[mode] = r.duration_s
                lead = (f"{name:5} {seed:>4} {len(path):>5} {len(turn_points(path)):>5} {len(wp):>4} "
                        f"{polyline_length(wp):>6.2f} {wp_ms:>6.2f}") if mode == "rest" else " " * 38
                print(f"{lead} | {mode:5} {r.n_knots:>5} {r.duration_s:>6.2f} {r.max_speed_m_s:>5.2f}/"
                      f"{veh.max_speed_m_s:<4.1f} {r.max_accel_m_s2:>5.2f}/{veh.max_accel_m_s2:<4.1f} "
                      f"{r.min_clearance_m:>7.3f} {r.inserted_knots:>3} {r.rest_waypoints:>3} {ms:>6.1f}")
            speedups.append(durations["rest"] / durations["blend"])
    return speedups


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--maps", nargs="+", default=["map1", "map2", "map3"])
    args = parser.parse_args()
    configs = [("as in the mission files (margin 0, nominal = cruise 2.0 m/s)", None, None),
               ("tighter: safety margin 0.25 m, nominal speed = max speed 3.0 m/s", 0.25, 3.0)]
    for title, margin, speed in configs:
        print(f"\n== {title}")
        ratios = run(args.maps, args.seeds, margin, speed)
        print(f"blend is {np.mean(ratios):.2f}x faster to fly than rest on average "
              f"(min {np.min(ratios):.2f}x, max {np.max(ratios):.2f}x)")
    print("\npath/turns/wps: grid points -> turn points -> waypoints; ins/rst: repair knots inserted / "
          "waypoints brought to rest; clear_m: min distance of the dense samples to the raw obstacles.")


if __name__ == "__main__":
    main()
