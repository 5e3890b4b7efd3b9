"""The planning pipeline, one way: mission spec -> problem -> planner -> grid path -> flight path (the waypoints
flown) -> trajectory."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .errors import PlanningError
from .flightpath import FlightPath, flight_path
from .planners.base import PlanResult, make_planner, planner_class
from .grid import BASE_BYTES_PER_POINT
from .problem import PlanningProblem, build_problem
from .spec import MissionSpec
from .trajectory import Trajectory, plan_trajectory


@dataclass(frozen=True)
class PipelineResult:
    spec: MissionSpec
    problem: PlanningProblem
    result: PlanResult
    waypoints: NDArray[np.float64]  # (K, 3) ENU metres, start first, goal last: the flight path's polyline
    trajectory: Trajectory
    flight: FlightPath  # how the waypoints were found (mode, source, standoff)


def planner_for(spec: MissionSpec, name: str | None = None, **overrides: Any):
    """The planner named (default: the mission's). It gets the mission's parameters when it is the mission's
    algorithm, and the budget and CLI overrides (population, iterations, variant) wherever it takes them."""
    name = name or spec.planner.algorithm
    params_cls = getattr(planner_class(name), "Params", None)
    takes = {f.name for f in dataclasses.fields(params_cls)} if params_cls else set()
    params: dict[str, Any] = dict(spec.planner.params) if name == spec.planner.algorithm else {}
    for key in ("population", "iterations"):
        if key in takes:
            params.setdefault(key, getattr(spec.planner, key))
    params.update({k: v for k, v in overrides.items() if v is not None and k in takes})
    return make_planner(name, **params)


def problem_for(spec: MissionSpec, planner: str | None = None) -> PlanningProblem:
    """The planning problem, with the memory guard sized for the planner that will run on it."""
    cls = planner_class(planner or spec.planner.algorithm)
    return build_problem(spec, bytes_per_point=BASE_BYTES_PER_POINT + getattr(cls, "bytes_per_point", 0.0))


def solve(spec: MissionSpec, planner: str | None = None, seed: int | None = None,
          problem: PlanningProblem | None = None, **overrides: Any) -> PlanResult:
    """Plan the grid path only (what the benchmark measures)."""
    seed = spec.planner.seed if seed is None else seed
    problem = problem or problem_for(spec, planner)
    result = planner_for(spec, planner, **overrides).solve(problem, np.random.default_rng(seed))
    return dataclasses.replace(result, seed=seed)


def smooth(spec: MissionSpec, problem: PlanningProblem, result: PlanResult) -> PipelineResult:
    """Flight path and trajectory for a planned path (``spec.flight.path`` and ``spec.flight.trajectory``);
    raise PlanningError if the path does not arrive."""
    if not result.reached:
        raise PlanningError(f"{result.planner} ({result.variant}) did not reach the goal: best path ends "
                            f"{result.cost.end:.2f} m short (cost {result.cost.total:.1f}); "
                            "try more iterations or another seed")
    flight = flight_path(spec, problem, result)
    trajectory = plan_trajectory(flight.points, problem.world, spec.vehicle, mode=spec.flight.trajectory)
    return PipelineResult(spec, problem, result, flight.points, trajectory, flight)


def run_pipeline(spec: MissionSpec, planner: str | None = None, seed: int | None = None,
                 **overrides: Any) -> PipelineResult:
    """Plan, extract waypoints and build a collision-checked trajectory; raise PlanningError on failure."""
    problem = problem_for(spec, planner)
    return smooth(spec, problem, solve(spec, planner, seed, problem, **overrides))
