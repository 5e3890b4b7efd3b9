"""A site planning problem: the world with its buildings and no-fly zones, the query, the search grids'
geometry and the memory the plan will take, checked before anything large is allocated.

No voxel grid of the whole map is built (``uavgso.sites.search`` builds block-sparse grids as it goes), so
the memory guard estimates the plan's peak resident memory instead: what the process holds already, what
planning a site adds beside the search (measured), and the larger of the coarse search (every point of the
coarse grid) and the fine search (the blocks of its tube, estimated from the straight distance). A plan
estimated above ``grid.max_memory_mb`` is refused (exit 2) before it starts; so is a fine search whose tube,
once known, would not fit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import psutil
from numpy.typing import NDArray

from ..cost import CostWeights
from ..errors import MissionFileError, UsageError
from ..flightpath import fitting_standoff
from ..geometry import World
from ..grid import axis_counts
from ..spec import MissionSpec
from .search import BLOCK, BYTES_PER_POINT, TUBE_STEPS, block_shape, coarse_factor

FloatArray = NDArray[np.float64]

MB = 2**20
#: the fine search's route against the straight distance, for the estimate (its tube is measured before it
#: is allocated, and refused if it would not fit)
DETOUR = 1.15
#: what the process adds while it plans a site beside the search's arrays: the compiled search, shortening
#: and trajectory kernels loaded, the route's and the trajectory's working arrays (measured,
#: benchmarks/bench_sites.py)
OVERHEAD_MB = 70.0
#: resident bytes per grid point of a search: ``blocked``, g, parent and heap slot are written for every
#: point, the heap's keys and items only for the points queued (of BYTES_PER_POINT allocated)
RESIDENT_BYTES_PER_POINT = 20.0


@dataclass(frozen=True)
class SiteProblem:
    """Everything the site planner sees. ``search_world`` is ``world`` with its obstacles grown by
    ``standoff_m`` more (the room the route keeps where it can)."""

    name: str
    world: World
    search_world: World
    standoff_m: float
    start: FloatArray
    goal: FloatArray
    step: FloatArray
    weights: CostWeights
    memory_mb: float  # the estimated peak of the whole plan
    fine_budget: int  # the most points a fine search may allocate

    @property
    def lo(self) -> FloatArray:
        return self.world.bounds_lo

    @property
    def hi(self) -> FloatArray:
        return self.world.bounds_hi


def resident_mb() -> float:
    """The process's resident memory now (psutil)."""
    return psutil.Process().memory_info().rss / MB


def search_points(lo: FloatArray, hi: FloatArray, step: FloatArray, distance_m: float) -> tuple[int, int]:
    """Grid points of the coarse search (every block) and, estimated, of the fine search's tube: the blocks
    within reach of a route DETOUR times the straight distance (a cylinder of the tube's radius plus half a
    block's diagonal)."""
    dims = np.array(axis_counts(lo, hi, step), np.int64)
    k = coarse_factor(dims)
    coarse = int(np.prod(block_shape(np.array(axis_counts(lo, hi, step * k))))) * BLOCK**3
    if k == 1:
        return coarse, 0
    reach = TUBE_STEPS * k * float(np.max(step)) + 0.5 * BLOCK * float(np.linalg.norm(step))
    tube = DETOUR * distance_m * math.pi * reach**2 / float(np.prod(step))
    return coarse, int(min(tube, float(np.prod(block_shape(dims))) * BLOCK**3))


def estimate_mb(spec: MissionSpec, distance_m: float) -> float:
    """The plan's estimated peak resident memory (module docstring), in MB."""
    lo, hi, step = np.array(spec.bounds.min, float), np.array(spec.bounds.max, float), np.array(spec.grid.steps)
    return resident_mb() + OVERHEAD_MB + max(search_points(lo, hi, step, distance_m)) * RESIDENT_BYTES_PER_POINT / MB


def fine_budget(spec: MissionSpec) -> int:
    """The most points a fine search may allocate within ``grid.max_memory_mb`` (all its arrays written)."""
    room = spec.grid.max_memory_mb - resident_mb() - OVERHEAD_MB
    return max(int(room * MB / BYTES_PER_POINT), 0)


def _inside(world: World, p: FloatArray) -> str | None:
    """What the point is inside of (an obstacle's label, or 'an obstacle'), or None."""
    for solid in world.inflated:
        if solid.contains(p)[0]:
            return getattr(solid, "label", "") or "an obstacle"
    return None


def _check_point(world: World, p: FloatArray, what: str) -> None:
    if not world.in_bounds(p)[0]:
        raise MissionFileError(f"{what}: {(np.round(p, 3) + 0.0).tolist()} is outside the bounds "
                               f"{np.round(world.bounds_lo, 3).tolist()}-{np.round(world.bounds_hi, 3).tolist()}")
    inside = _inside(world, p)
    if inside:
        raise MissionFileError(f"{what}: {(np.round(p, 3) + 0.0).tolist()} is inside {inside} (inflated by "
                               f"safety_margin_m={world.margin:g})")


def build_site_problem(spec: MissionSpec) -> SiteProblem:
    """Check the query against the site and the memory guard; MissionFileError (exit 2) naming what is wrong."""
    if any(getattr(ob, "type", "") == "threat" for ob in spec.obstacles):
        raise UsageError("planner anyangle does not weigh threat areas (it minimises length); use mgso, optimal "
                         "or dijkstra on a map with threats")
    world = World.from_spec(spec)
    start, goal = np.array(spec.start, float), np.array(spec.goal, float)
    _check_point(world, start, "start")
    _check_point(world, goal, "goal")
    need = estimate_mb(spec, float(np.linalg.norm(goal - start)))
    if need > spec.grid.max_memory_mb:
        raise MissionFileError(f"grid: the plan would need ~{need:.0f} MB at step {spec.grid.steps}, more than "
                               f"grid.max_memory_mb ({spec.grid.max_memory_mb:g} MB); use a coarser step or raise "
                               "the limit")
    standoff = fitting_standoff(world, np.vstack([start, goal]), spec.flight.standoff_m)
    search_world = World.from_spec(spec, margin=world.margin + standoff) if standoff > 0 else world
    return SiteProblem(spec.name, world, search_world, standoff, start, goal, np.array(spec.grid.steps, float),
                       CostWeights.from_spec(spec.cost), need, fine_budget(spec))
