"""The planning pipeline, one way: mission spec -> problem -> planner -> grid path -> flight path (the waypoints
flown) -> trajectory."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from .ends import with_true_ends
from .errors import MissionFileError, PlanningError, UsageError
from .flightpath import FlightPath, flight_path
from .planners.base import PlanResult, Planner, Termination, make_planner, planner_specs
from .grid import BASE_BYTES_PER_POINT, estimate_bytes
from .problem import PlanningProblem, build_problem
from .spec import MissionSpec
from .trajectory import Trajectory, plan_trajectory

if TYPE_CHECKING:
    from .sites.problem import SiteProblem


@dataclass(frozen=True)
class PipelineResult:
    spec: MissionSpec
    problem: "PlanningProblem | SiteProblem"
    result: PlanResult
    waypoints: NDArray[np.float64]  # (K, 3) ENU metres, start first, goal last: the flight path's polyline
    trajectory: Trajectory
    flight: FlightPath  # how the waypoints were found (mode, source, standoff)


def planner_for(spec: MissionSpec, name: str | None = None, **overrides: Any):
    """The planner named (default: the mission's). It gets the mission's parameters when it is the mission's
    algorithm, and the budget and CLI overrides (population, iterations, variant) wherever it takes them."""
    name = name or spec.planner.algorithm
    takes = planner_specs(name).param_names
    params: dict[str, Any] = dict(spec.planner.params) if name == spec.planner.algorithm else {}
    for key in ("population", "iterations"):
        if key in takes:
            params.setdefault(key, getattr(spec.planner, key))
    params.update({k: v for k, v in overrides.items() if v is not None and k in takes})
    return make_planner(name, **params)


SITE_PLANNER = "anyangle"


def problem_for(spec: MissionSpec, planner: str | None = None) -> "PlanningProblem | SiteProblem":
    """The planning problem, with the memory guard sized for the planner that will run on it: a site problem
    (no voxel grid) for ``anyangle``, the dense voxel grid for the paper's planners, which cannot run on a
    site (their grid holds boxes and cylinders only)."""
    name = planner or spec.planner.algorithm
    specs = planner_specs(name)
    if name == SITE_PLANNER:
        from .sites.problem import build_site_problem

        return build_site_problem(spec)
    if spec.is_site:
        n = sum(1 for ob in spec.obstacles if ob.type in ("prism", "no_fly"))
        raise UsageError(f"planner {name} cannot run on a site mission ({n} building or no-fly obstacles): the "
                         f"paper's planners search a voxel grid of boxes and cylinders; use planner "
                         f"{SITE_PLANNER} (planner.algorithm: {SITE_PLANNER}, or --planner {SITE_PLANNER})")
    return build_problem(spec, bytes_per_point=BASE_BYTES_PER_POINT + specs.bytes_per_point)


def check_memory(spec: MissionSpec, problem: PlanningProblem, planner: Planner) -> None:
    """The memory guard for the planner's working set: the grid plus what the planner holds (a swarm's paths,
    pairwise distances and history grow with population and iterations) must fit ``grid.max_memory_mb``,
    else MissionFileError (exit 2) before the planner allocates anything."""
    need_mb = planner.working_set_bytes(problem) / 2**20
    if need_mb <= 0:  # the exact searches and sites: their working set is in the problem's estimate
        return
    grid_mb = estimate_bytes(spec, BASE_BYTES_PER_POINT + planner.specs.bytes_per_point) / 2**20
    if grid_mb + need_mb > spec.grid.max_memory_mb:
        p = planner.params  # type: ignore[attr-defined]
        raise MissionFileError(
            f"planner.population {p.population}, planner.iterations {p.iterations}: {planner.name} would need "
            f"~{need_mb:.3g} MB beside the grid's {grid_mb:.3g} MB, more than grid.max_memory_mb "
            f"({spec.grid.max_memory_mb:g} MB); use a smaller population (or fewer iterations) or raise the limit")


def solve(spec: MissionSpec, planner: str | None = None, seed: int | None = None,
          problem: "PlanningProblem | SiteProblem | None" = None, until: Termination | None = None,
          **overrides: Any) -> PlanResult:
    """Plan the grid path only (what the benchmark measures); the planner's memory is checked first. ``until``
    stops an iterative planner early (a time budget or a cancel; default: its iterations). A grid path is
    framed by the mission's own start and goal where they lie off the grid (``uavgso.ends``)."""
    seed = spec.planner.seed if seed is None else seed
    problem = problem or problem_for(spec, planner)
    algorithm = planner_for(spec, planner, **overrides)
    check_memory(spec, problem, algorithm)
    result = algorithm.solve(problem, np.random.default_rng(seed), until)
    if isinstance(problem, PlanningProblem):  # the paths of the grid planners: from the start to the goal themselves
        result = with_true_ends(problem, result)
    return dataclasses.replace(result, seed=seed)


def smooth(spec: MissionSpec, problem: "PlanningProblem | SiteProblem", result: PlanResult) -> PipelineResult:
    """Flight path and trajectory for a planned path (``spec.flight.path`` and ``spec.flight.trajectory``);
    raise PlanningError if the path does not arrive."""
    if not result.reached:
        raise PlanningError(f"{result.planner} ({result.variant}) did not reach the goal: best path ends "
                            f"{result.cost.end:.2f} m short (cost {result.cost.total:.1f}); "
                            "try more iterations or another seed")
    if isinstance(problem, PlanningProblem):
        flight = flight_path(spec, problem, result)
        trajectory = plan_trajectory(flight.points, problem.world, spec.vehicle, mode=spec.flight.trajectory)
    else:
        from .sites.planner import site_flight_path, trajectory_resolution

        flight = site_flight_path(problem, result, spec.flight.path)
        trajectory = plan_trajectory(flight.points, problem.world, spec.vehicle, mode=spec.flight.trajectory,
                                     **trajectory_resolution(flight.length_m))
    return PipelineResult(spec, problem, result, flight.points, trajectory, flight)


def run_pipeline(spec: MissionSpec, planner: str | None = None, seed: int | None = None,
                 **overrides: Any) -> PipelineResult:
    """Plan, extract waypoints and build a collision-checked trajectory; raise PlanningError on failure."""
    problem = problem_for(spec, planner)
    return smooth(spec, problem, solve(spec, planner, seed, problem, **overrides))
