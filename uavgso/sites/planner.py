"""``anyangle``: the planner that runs on sites, and the polyline a site plan flies.

The paper's planners minimise their cost over 6-connected paths of a dense voxel grid, which a site at
kilometre scale does not fit in (and whose boxes cannot hold a building's footprint). ``anyangle`` plans the
shortest route it can find in any direction instead: the coarse-to-fine Lazy Theta* of
``uavgso.sites.search`` among the obstacles grown by the flight path's standoff (where that finds none,
among the planning margin's), on any mission without threat areas (a paper map too: its grid is then the
map's own). Its result is a ``PlanResult`` like every planner's: ``path`` is the route (start, grid points,
goal), ``cost`` the paper's formula on it (fuel its length, or its point count for ``fuel: nodes``; a turn
at every interior point; end 0, the route ends at the goal), ``evaluations`` the grid points expanded, and
``params`` the searches' grid steps, sizes and expansions.

The flight path of a site plan (``site_flight_path``) is the route shortened in the continuous map
(``uavgso.shorten``), among the same grown obstacles, and certified with ``World.segments_free`` in the
planning world; ``flight.path: paper`` flies the route as found.
"""

from __future__ import annotations

import time

import numpy as np

from ..cost import CostBreakdown
from ..errors import PlanningError, UsageError
from ..flightpath import FlightPath
from ..planners.base import PlannerSpecs, PlanResult, PlanStatus, Termination
from ..shorten import polyline_length, shorten
from .problem import SiteProblem
from .search import site_route


class AnyAnglePlanner:
    """Coarse-to-fine Lazy Theta* on block-sparse grids (``uavgso.sites.search``); deterministic."""

    name = "anyangle"
    variant = "default"
    specs = PlannerSpecs(stochastic=False, iterative=False)

    def working_set_bytes(self, problem: SiteProblem) -> float:
        return 0.0  # all of it is in the site problem's estimate

    def solve(self, problem: SiteProblem, rng: np.random.Generator | None = None,
              until: Termination | None = None) -> PlanResult:
        if until is not None and until.cancelled:
            raise PlanningError("planner anyangle: cancelled before it started")
        if not isinstance(problem, SiteProblem):
            raise UsageError("planner anyangle plans on a site problem (uavgso.sites.problem.build_site_problem)")
        started = time.perf_counter()
        attempts = [(problem.search_world, problem.standoff_m)]
        if problem.standoff_m > 0:
            attempts.append((problem.world, 0.0))
        for k, (world, standoff) in enumerate(attempts):
            try:
                route = site_route(problem.start, problem.goal, problem.lo, problem.hi, problem.step, world,
                                   problem.fine_budget)
                break
            except PlanningError:
                if k == len(attempts) - 1:
                    raise
        pts = route.points
        length = polyline_length(pts)
        w = problem.weights
        fuel = float(len(pts)) if w.fuel_nodes else length
        turns = max(len(pts) - 2, 0)
        cost = CostBreakdown(w.k1 * fuel + w.k2 * turns, fuel, turns, 0.0, 0.0, length)
        idx = np.rint((pts - problem.lo) / problem.step).astype(np.int64)
        levels = [{"step_m": lv.step_m, "points": lv.points, "expanded": lv.expanded, "weight": lv.weight}
                  for lv in route.levels]
        params = {"standoff_m": standoff, "levels": levels, "memory_estimate_mb": round(problem.memory_mb, 1)}
        return PlanResult(PlanStatus.SUCCESS, self.name, self.variant, None, idx, pts, cost, route.expanded,
                          (cost.total,), time.perf_counter() - started, params)


def site_flight_path(problem: SiteProblem, result: PlanResult, mode: str) -> FlightPath:
    """The polyline a site plan flies (module docstring): every leg free by the reference test."""
    started = time.perf_counter()
    if mode not in ("shortest", "planned", "paper"):
        raise ValueError(f"flight path mode must be shortest, planned or paper, got {mode!r}")
    standoff = float(result.params.get("standoff_m", 0.0))
    points = result.path
    if mode != "paper":
        points = shorten(points, problem.search_world if standoff > 0 else problem.world)
    if not problem.world.path_free(points):  # never seen: the route and its shortening are certified
        raise PlanningError(f"{problem.name}: the flight path is not collision-free")
    source = "any-angle" if mode != "paper" else "planned"
    return FlightPath(points, mode, source, standoff, time.perf_counter() - started)


def trajectory_resolution(length_m: float) -> dict[str, float]:
    """How finely the trajectory of a flight path this long is tabulated, stepped and sampled: the defaults
    (1 cm tables, 20 ms steps, 2 cm samples) up to some 300 m, growing with the length to 25 cm tables, 0.2 s
    steps and 25 cm samples at 3 km (at the defaults a 3 km flight takes the time law tens of seconds). The
    clearance check keeps its bound: the curve within 1 mm of the tested chords between samples. (Coarser
    saves a second and can bring corners to rest: on the 500 m city, length / 8000 for the tables and
    / 10000 for the steps gave a trajectory of 89.9 s against 85.4 s.)"""
    return {"table_step_m": float(np.clip(length_m / 12_000.0, 0.01, 0.25)),
            "dt_s": float(np.clip(length_m / 15_000.0, 0.02, 0.2)),
            "sample_spacing_m": float(np.clip(length_m / 12_000.0, 0.02, 0.25))}
