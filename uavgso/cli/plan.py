"""``uavgso plan``: plan a mission and print a summary, or the result as one JSON object."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from ..pipeline import PipelineResult, problem_for, smooth, solve
from ..planners.base import PLANNERS, PlanResult
from ..mission_file import load_mission
from . import argtypes


def add_planner_options(p: argparse.ArgumentParser) -> None:
    """Options shared by every command that plans."""
    p.add_argument("--planner", choices=sorted(PLANNERS), help="planner (default: the mission's planner.algorithm)")
    p.add_argument("--seed", type=argtypes.seed, help="random seed (default: the mission's planner.seed)")
    p.add_argument("--population", type=argtypes.count, help="swarm size (metaheuristics)")
    p.add_argument("--iterations", type=argtypes.non_negative_int, help="iterations (metaheuristics)")
    p.add_argument("--variant", choices=("default", "paper"),
                   help="metaheuristic variant: default (with local search) or paper (as written)")


def planner_overrides(args: argparse.Namespace) -> dict[str, Any]:
    return {"population": args.population, "iterations": args.iterations, "variant": args.variant}


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("plan", help="plan a collision-free path and trajectory for a mission file",
                       description="Plan a mission: grid path, the flight path (near-shortest, or Algorithm 4's "
                                   "waypoints) and a certified trajectory.",
                       epilog="example: uavgso plan missions/map1.yaml --planner mgso --seed 3 --json")
    p.add_argument("mission", help="mission YAML file")
    add_planner_options(p)
    p.add_argument("--json", action="store_true", help="print the result as one JSON object on stdout")
    p.set_defaults(func=run)


def result_json(r: PlanResult) -> dict[str, Any]:
    """The planner-level fields of the JSON contract."""
    return {
        "status": r.status.value, "planner": r.planner, "variant": r.variant, "seed": r.seed,
        "cost": r.cost.as_dict(), "reached": r.reached, "evaluations": r.evaluations,
        "history": list(r.history), "path": r.path.round(6).tolist(), "elapsed_s": r.elapsed_s,
    }


def pipeline_json(out: PipelineResult) -> dict[str, Any]:
    """The JSON contract: the planner's fields, the flown waypoints, the trajectory; and, added by issue 10,
    the paper's cost of the grid path beside the flown polyline's length, how the flight path was found and
    the trajectory's certificate (mode, jerk and vertical maxima, limits)."""
    d = result_json(out.result)
    d["mission"] = out.spec.name
    d["waypoints"] = out.waypoints.round(6).tolist()
    rep = out.trajectory.report
    d["trajectory"] = rep.to_json() | rep.details_json()
    d["paper_cost"] = out.result.cost.total
    d["grid_path_length_m"] = out.result.cost.length_m
    d["flown_length_m"] = out.flight.length_m
    d["flight_path"] = out.flight.to_json()
    if "levels" in out.result.params:  # the site planner: its searches (grid steps, sizes, expansions)
        d["search"] = out.result.params
    return d


def run(args: argparse.Namespace) -> int:
    spec = load_mission(args.mission)
    problem = problem_for(spec, args.planner)
    result = solve(spec, args.planner, args.seed, problem, **planner_overrides(args))
    if not result.reached and args.json:  # scripts still get the (incomplete) result; the exit code says 6
        print(json.dumps(result_json(result) | {"mission": spec.name, "waypoints": [], "trajectory": None,
                                                "paper_cost": result.cost.total,
                                                "grid_path_length_m": result.cost.length_m, "flown_length_m": None,
                                                "flight_path": None}))
    out = smooth(spec, problem, result)
    if args.json:
        print(json.dumps(pipeline_json(out)))
        return 0
    r, rep = out.result, out.trajectory.report
    print(f"{spec.name}: {r.planner} ({r.variant}) seed {r.seed}: {r.status.value}, cost {r.cost.total:.2f} "
          f"(fuel {r.cost.fuel:.2f}, turns {r.cost.turns}, end {r.cost.end:.2f}"
          f"{f', threat {r.cost.threat:.2f}' if r.cost.threat else ''}), {len(r.path)} grid points, "
          f"{r.evaluations} evaluations, {r.elapsed_s:.2f} s")
    print(f"  {len(out.waypoints)} waypoints ({out.flight.mode} flight path, {out.flight.length_m:.2f} m flown, grid "
          f"path {r.cost.length_m:.2f} m); {rep.mode} trajectory {rep.duration_s:.1f} s, max speed "
          f"{rep.max_speed_m_s:.2f} m/s, max accel {rep.max_accel_m_s2:.2f} m/s^2, max jerk {rep.max_jerk_m_s3:.2f} "
          f"m/s^3, min clearance {rep.min_clearance_m:.2f} m", file=sys.stdout)
    return 0
