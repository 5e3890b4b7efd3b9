"""A planning problem: the world, its voxel grid, the start/goal snapped to grid points, and the cost."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from .cost import CostWeights
from .errors import MissionFileError, PlanningError, UsageError
from .geometry import World
from .grid import BASE_BYTES_PER_POINT, VoxelGrid, build_grid
from .spec import MissionSpec

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True)
class PlanningProblem:
    """Everything a planner sees. ``start``/``goal`` are the mission's points; ``*_idx`` the grid points used."""

    name: str
    world: World
    grid: VoxelGrid
    start: FloatArray
    goal: FloatArray
    start_idx: IntArray
    goal_idx: IntArray
    weights: CostWeights

    @property
    def start_flat(self) -> int:
        return int(np.ravel_multi_index(tuple(self.start_idx), self.grid.shape))

    @property
    def goal_flat(self) -> int:
        return int(np.ravel_multi_index(tuple(self.goal_idx), self.grid.shape))


def _snap(world: World, grid: VoxelGrid, p: FloatArray, what: str) -> IntArray:
    if not world.in_bounds(p)[0]:
        raise MissionFileError(f"{what}: {p.tolist()} is outside the bounds "
                               f"{world.bounds_lo.tolist()}-{world.bounds_hi.tolist()}")
    if not world.points_free(p)[0]:
        raise MissionFileError(f"{what}: {p.tolist()} is inside or on an obstacle "
                               f"(inflated by safety_margin_m={world.margin})")
    idx = grid.nearest_index(p)
    q = grid.point(idx)
    if not grid.is_free(idx) or not world.segments_free(p, q)[0]:
        raise MissionFileError(f"{what}: {p.tolist()} has no free grid point within reach "
                               f"(nearest {np.round(q, 6).tolist()} is blocked); use a finer grid step")
    return idx


def build_problem(spec: MissionSpec, *, bytes_per_point: float = BASE_BYTES_PER_POINT) -> PlanningProblem:
    """Validate the query against the map and build the problem; raise on bad or unreachable queries.

    ``bytes_per_point`` is the memory the grid and the intended planner need per grid point; a grid whose
    estimate exceeds ``grid.max_memory_mb`` is refused before anything large is allocated.
    """
    if spec.is_site:
        raise UsageError(f"{spec.name}: a site mission (building and no-fly obstacles) has no voxel grid for the "
                         "paper's planners: plan it with planner anyangle")
    world = World.from_spec(spec)
    grid = build_grid(spec, world, bytes_per_point=bytes_per_point)
    start = np.array(spec.start, float)
    goal = np.array(spec.goal, float)
    s = _snap(world, grid, start, "start")
    g = _snap(world, grid, goal, "goal")
    labels, _ = ndimage.label(~grid.blocked)  # 6-connectivity, the planners' moves
    if labels[tuple(s)] != labels[tuple(g)]:
        raise PlanningError(f"goal {goal.tolist()} is unreachable from start {start.tolist()}: "
                            "obstacles separate them on this grid")
    return PlanningProblem(spec.name, world, grid, start, goal, s, g, CostWeights.from_spec(spec.cost))
