"""The polyline the vehicle flies: from the planner's grid path to a near-shortest path in any direction.

The planners minimise the paper's cost over 6-connected grid paths, and Algorithm 4's waypoints keep their
axis-aligned detours. This stage, between the grid path and the trajectory, finds the flown polyline:

- ``paper``: Algorithm 4's waypoints as they are (the paper's pipeline);
- ``planned``: the planner's way round the obstacles, straightened: Lazy Theta* (``uavgso.anyangle``)
  restricted to a tube of grid points around the grid path, then shortened (``uavgso.shorten``);
- ``shortest`` (default): the shorter of ``planned`` and the same search over the whole grid, so the vehicle
  may take another way round than the planner when that way is shorter.

Where it can, the flight path keeps ``flight.standoff_m`` from the inflated obstacles (it is searched and
shortened among obstacles inflated by that much more): a polyline that touches an obstacle at a corner
leaves the trajectory no room to round that corner, so it would have to slow almost to a stop there. The
standoff shrinks to fit the start and the goal, and is dropped where a passage is too narrow for it. On maps
with soft threat areas the length-only search would fly through them, so there the grid waypoints are
shortened directly, spending no more metres inside threats than they do.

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


@dataclass(frozen=True)
class FlightPath:
    """The flown polyline and how it was found."""

    points: FloatArray  # (K, 3) ENU, start first, goal last
    mode: str  # shortest | planned | paper
    source: str  # the candidate flown: "grid" (Algorithm 4), "planned" or "any-angle"
    grid_waypoints: FloatArray  # Algorithm 4's waypoints of the grid path
    standoff_m: float  # the standoff the flown candidate keeps (0 where none fitted)
    candidates_m: dict[str, float]  # length of every candidate tried
    elapsed_s: float

    @property
    def length_m(self) -> float:
        return polyline_length(self.points)

    def to_json(self) -> dict[str, object]:
        return {"mode": self.mode, "source": self.source, "length_m": self.length_m,
                "grid_waypoints_length_m": polyline_length(self.grid_waypoints), "standoff_m": self.standoff_m,
                "candidates_m": dict(self.candidates_m), "elapsed_s": self.elapsed_s}


def _fitting_standoff(world: World, problem: PlanningProblem, standoff_m: float) -> float:
    """The standoff, shrunk so that the start and the goal stay outside the grown obstacles."""
    if standoff_m <= 0 or not world.inflated:
        return 0.0
    ends = np.vstack([problem.start, problem.goal])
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
    grid_wp = extract_waypoints(result.path, problem.world, start=problem.start, goal=problem.goal)
    if mode == "paper":
        return FlightPath(grid_wp, mode, "grid", grid_wp, 0.0, {"grid": polyline_length(grid_wp)},
                          time.perf_counter() - started)
    if mode not in ("planned", "shortest"):
        raise ValueError(f"flight path mode must be shortest, planned or paper, got {mode!r}")
    world = problem.world
    if world.threats:
        pts = shorten(grid_wp, world)
        return FlightPath(pts, mode, "planned", grid_wp, 0.0, {"planned": polyline_length(pts)},
                          time.perf_counter() - started)
    standoff = _fitting_standoff(world, problem, spec.flight.standoff_m)
    tube = _tube(problem, result.path)
    candidates: dict[str, tuple[FloatArray, float]] = {}
    for margin in ((standoff, 0.0) if standoff > 0 else (0.0,)):
        if margin:
            search_world = World.from_spec(spec, margin=world.margin + margin)
            blocked = build_grid(spec, search_world).blocked
        else:
            search_world, blocked = world, problem.grid.blocked
        found = {"planned": _search(problem, search_world, blocked | ~tube)}
        if found["planned"] is None and margin == 0.0:
            found["planned"] = shorten(grid_wp, world)  # the tube always holds the grid path itself
        if mode == "shortest":
            found["any-angle"] = _search(problem, search_world, blocked)
        candidates.update({k: (v, margin) for k, v in found.items() if v is not None and k not in candidates})
        if len(candidates) == len(found):
            break
    lengths = {k: polyline_length(v) for k, (v, _) in candidates.items()}
    source = min(lengths, key=lengths.get)
    pts, margin = candidates[source]
    if not world.path_free(pts):  # never seen: every candidate is certified by the reference test
        raise PlanningError(f"{spec.name}: the flight path is not collision-free")
    return FlightPath(pts, mode, source, grid_wp, margin, lengths, time.perf_counter() - started)
