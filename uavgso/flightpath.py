"""The polyline the vehicle flies: from the planner's grid path to a near-shortest path in any direction.

The planners minimise the paper's cost over 6-connected grid paths, and Algorithm 4's waypoints keep their
axis-aligned detours. This stage, between the grid path and the trajectory, finds the flown polyline:

- ``paper``: Algorithm 4's waypoints as they are (the paper's pipeline);
- ``shortest`` (default): Lazy Theta* (``uavgso.anyangle``) over the whole grid, then shortened
  (``uavgso.shorten``): the vehicle may take another way round than the planner, where that is shorter;
- ``planned``: the planner's way round the obstacles, straightened: the same search restricted to a tube of
  grid points around the grid path, then shortened.

Where it can, the flight path keeps ``flight.standoff_m`` from the inflated obstacles (it is searched and
shortened among obstacles inflated by that much more): a polyline that touches an obstacle at a corner
leaves the trajectory no room to round that corner, so it would have to slow almost to a stop there. The
standoff shrinks to fit the start and the goal, and where a passage is too narrow for it the path keeps a
quarter, a sixteenth, or at least a tenth of a millimetre (so that waypoints rounded to micrometres, as in
JSON, stay free). On maps
with soft threat areas the length-only search would fly through them, so there (and, never seen, where no
search finds a way) Algorithm 4's waypoints are shortened directly, spending no more metres inside threats
than they do.

Every leg of the result is free by ``World.segments_free`` in the planning world.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from .anyangle import any_angle_path
from .errors import PlanningError
from .geometry import World
from .grid import build_grid
from .planners.base import PlanResult
from .problem import PlanningProblem
from .shorten import polyline_length, shorten
from .spec import MissionSpec
from .waypoints import extract_waypoints

FloatArray = NDArray[np.float64]

_TUBE_CELLS = 3  # the planned route's tube: grid points within this many steps of the grid path
_ROUNDING_M = 1e-4  # the least room a flight path keeps where it can


@dataclass(frozen=True)
class FlightPath:
    """The flown polyline and how it was found."""

    points: FloatArray  # (K, 3) ENU, start first, goal last
    mode: str  # shortest | planned | paper
    source: str  # what was flown: "any-angle", "planned" (the tube search) or "grid" (Algorithm 4's waypoints)
    standoff_m: float  # the standoff it keeps from the inflated obstacles (0 where none fitted)
    elapsed_s: float

    @property
    def length_m(self) -> float:
        return polyline_length(self.points)

    def to_json(self) -> dict[str, object]:
        return {"mode": self.mode, "source": self.source, "length_m": self.length_m, "standoff_m": self.standoff_m,
                "elapsed_s": self.elapsed_s}


def fitting_standoff(world: World, ends: FloatArray, standoff_m: float) -> float:
    """A standoff shrunk so that the points ``ends`` (the start and the goal) stay outside the grown obstacles."""
    if standoff_m <= 0 or not world.inflated:
        return 0.0
    room = np.min([s.distance(ends) for s in world.inflated])
    return float(min(standoff_m, 0.5 * room))


def _tube(problem: PlanningProblem, path: FloatArray) -> NDArray[np.bool_]:
    """Grid points within _TUBE_CELLS steps (26-connected) of the grid path."""
    grid = problem.grid
    mask = np.zeros(grid.shape, dtype=bool)
    idx = grid.nearest_index(path)
    mask[tuple(idx.T)] = True
    return ndimage.binary_dilation(mask, structure=np.ones((3, 3, 3), bool), iterations=_TUBE_CELLS)


def _search(problem: PlanningProblem, world: World, blocked: NDArray[np.bool_]) -> FloatArray | None:
    """Lazy Theta* among ``world``'s obstacles on the grid points not ``blocked``, shortened; None if none."""
    try:
        found = any_angle_path(problem, world=world, blocked=blocked)
    except PlanningError:
        return None
    return shorten(found.points, world)


def flight_path(spec: MissionSpec, problem: PlanningProblem, result: PlanResult,
                mode: str | None = None) -> FlightPath:
    """The polyline to fly for a planned grid path (see the module docstring)."""
    started = time.perf_counter()
    mode = mode or spec.flight.path
    if mode not in ("shortest", "planned", "paper"):
        raise ValueError(f"flight path mode must be shortest, planned or paper, got {mode!r}")
    world = problem.world

    def done(points: FloatArray, source: str, standoff: float) -> FlightPath:
        if not world.path_free(points):  # never seen: every candidate is certified by the reference test
            raise PlanningError(f"{spec.name}: the flight path is not collision-free")
        return FlightPath(points, mode, source, standoff, time.perf_counter() - started)

    if mode == "paper" or world.threats:
        grid_wp = extract_waypoints(result.path, world, start=problem.start, goal=problem.goal)
        return done(grid_wp if mode == "paper" else shorten(grid_wp, world), "grid", 0.0)
    tube = None
    # the standoff, else a quarter or a sixteenth of it, else a tenth of a millimetre (so that waypoints
    # rounded to micrometres, as in JSON, stay free), else none
    standoff = spec.flight.standoff_m
    tries = [max(m, _ROUNDING_M) for m in (standoff, standoff / 4, standoff / 16)] + [0.0]
    ends = np.vstack([problem.start, problem.goal])
    for margin in dict.fromkeys(fitting_standoff(world, ends, m) for m in tries):
        if margin:
            search_world = World.from_spec(spec, margin=world.margin + margin)
            blocked = build_grid(spec, search_world).blocked
        else:
            search_world, blocked = world, problem.grid.blocked
        if mode == "shortest":
            found = _search(problem, search_world, blocked)
            if found is not None:
                return done(found, "any-angle", margin)
        tube = _tube(problem, result.path) if tube is None else tube
        found = _search(problem, search_world, blocked | ~tube)
        if found is not None:
            return done(found, "planned", margin)
    grid_wp = extract_waypoints(result.path, world, start=problem.start, goal=problem.goal)
    return done(shorten(grid_wp, world), "grid", 0.0)  # (never seen) no search found its way
