"""One interface for every planner: ``planner.solve(problem, rng, until) -> PlanResult``, and a registry by name.

Like scipy.optimize's result objects, a PlanResult carries the status, the path, the cost breakdown, the
number of cost evaluations, the best-cost history per iteration, the elapsed time and the parameters used,
and it is truthy when a path reaching the goal was found. Each planner class declares what it is in
``specs`` (:class:`PlannerSpecs`), so that callers never probe its attributes, and takes a
:class:`Termination` condition, as OMPL's planners take a PlannerTerminationCondition.
"""

from __future__ import annotations

import dataclasses
import importlib
import threading
import time
from dataclasses import dataclass, field
from enum import Enum
from typing import Any, ClassVar, Protocol

import numpy as np
from numpy.typing import NDArray

from ..cost import CostBreakdown, path_cost
from ..errors import PlanningError, UsageError
from ..problem import PlanningProblem


class PlanStatus(str, Enum):
    SUCCESS = "success"  # the path reaches the goal
    INCOMPLETE = "incomplete"  # the best path found stops short of the goal (C_end > 0)
    FAILED = "failed"  # no path at all


@dataclass(frozen=True)
class PlanResult:
    status: PlanStatus
    planner: str
    variant: str
    seed: int | None
    path_idx: NDArray[np.int64]  # (n, 3) grid indices
    path: NDArray[np.float64]  # (n, 3) ENU metres
    cost: CostBreakdown
    evaluations: int
    history: tuple[float, ...]
    elapsed_s: float
    params: dict[str, Any] = field(default_factory=dict)

    @property
    def reached(self) -> bool:
        return self.status is PlanStatus.SUCCESS

    def __bool__(self) -> bool:
        return self.reached


@dataclass(frozen=True)
class PlannerSpecs:
    """What a planner is. ``stochastic``: its search draws from the rng, so benchmarks run it once per seed
    (the metaheuristics; dijkstra's ``random`` tie-break is a study of tie-breaks and runs once like the
    other exact searches); ``iterative``: it improves over iterations, reports a best cost per iteration in
    ``history`` and stops on :class:`Termination`; ``bytes_per_point``: its memory per grid point beyond
    the grid's own (the exact searches' state arrays), for the memory guard; ``params``: its frozen
    parameter dataclass (None: it takes no parameters)."""

    stochastic: bool
    iterative: bool
    bytes_per_point: float = 0.0
    params: type | None = None

    @property
    def param_names(self) -> frozenset[str]:
        return frozenset(f.name for f in dataclasses.fields(self.params)) if self.params else frozenset()


@dataclass(frozen=True)
class Termination:
    """When an iterative planner stops (OMPL's termination condition): after ``iterations`` iterations
    (None: its ``iterations`` parameter), once ``time_s`` seconds have passed since ``solve`` began, or when
    ``cancel`` is set, whichever comes first; checked before each iteration, so a run that stops early
    still returns its best path so far. An exact search is one compiled call: it honours only a ``cancel``
    set before it starts."""

    iterations: int | None = None
    time_s: float | None = None
    cancel: threading.Event | None = None

    def __post_init__(self) -> None:
        if self.iterations is not None and self.iterations < 0:
            raise ValueError("iterations must be >= 0")
        if self.time_s is not None and not self.time_s >= 0:
            raise ValueError("time_s must be >= 0")

    def stops(self, iteration: int, started: float, default_iterations: int) -> bool:
        """Whether to stop before iteration ``iteration`` (0-based) of a run that began at ``started``
        (``time.perf_counter()``)."""
        limit = default_iterations if self.iterations is None else self.iterations
        return (iteration >= limit or (self.time_s is not None and time.perf_counter() - started >= self.time_s)
                or self.cancelled)

    @property
    def cancelled(self) -> bool:
        return self.cancel is not None and self.cancel.is_set()


class Planner(Protocol):
    """What every planner provides. Constructors only store parameters."""

    name: str
    variant: str
    specs: ClassVar[PlannerSpecs]

    def solve(self, problem: PlanningProblem, rng: np.random.Generator,
              until: Termination | None = None) -> PlanResult: ...

    def working_set_bytes(self, problem: PlanningProblem) -> float:
        """Memory it holds beyond the grid while solving (0: all of it is per grid point, in ``specs``)."""
        ...


def refuse_if_cancelled(planner: Planner, until: Termination | None) -> None:
    """What an exact search does with its termination condition: nothing to stop mid-way (one compiled
    call), so only a cancel set before it starts stops it, with PlanningError."""
    if until is not None and until.cancelled:
        raise PlanningError(f"planner {planner.name}: cancelled before it started")


def make_result(planner: Planner, problem: PlanningProblem, path_flat: NDArray[np.int64], *,
                seed: int | None, evaluations: int, history: list[float] | tuple[float, ...],
                started: float, params: dict[str, Any]) -> PlanResult:
    """Build a PlanResult from a flat-index path, computing its cost and status."""
    g = problem.grid
    path_flat = np.asarray(path_flat, np.int64)
    idx = np.column_stack(np.unravel_index(path_flat, g.shape)).astype(np.int64)
    cost = path_cost(path_flat, g.shape, g.step, problem.goal_idx, problem.weights, g.threat.ravel())
    status = PlanStatus.SUCCESS if path_flat[-1] == problem.goal_flat else PlanStatus.INCOMPLETE
    return PlanResult(status, planner.name, planner.variant, seed, idx, g.point(idx), cost, evaluations,
                      tuple(float(h) for h in history), time.perf_counter() - started, params)


# name -> "module:Class"; modules are imported on first use (they compile numba kernels).
PLANNERS: dict[str, str] = {
    "mgso": "uavgso.planners.mgso:MGSOPlanner",
    "optimal": "uavgso.planners.optimal:OptimalPlanner",
    "dijkstra": "uavgso.planners.dijkstra:DijkstraPlanner",
    "pso": "uavgso.planners.pso:PSOPlanner",
    "iba": "uavgso.planners.iba:IBAPlanner",
    "bbo": "uavgso.planners.bbo:BBOPlanner",
    "anyangle": "uavgso.sites.planner:AnyAnglePlanner",  # the site planner (also runs on the paper's maps)
}


def planner_class(name: str) -> Any:
    try:
        module, cls = PLANNERS[name].split(":")
    except KeyError:
        raise UsageError(f"unknown planner {name!r} (known: {', '.join(sorted(PLANNERS))})") from None
    return getattr(importlib.import_module(module), cls)


def planner_specs(name: str) -> PlannerSpecs:
    """What the planner called ``name`` is (a one-line UsageError for an unknown name)."""
    return planner_class(name).specs


def make_planner(name: str, **params: Any) -> Planner:
    """Instantiate a planner by name; unknown or ill-typed parameters are a one-line UsageError."""
    cls = planner_class(name)
    params_cls = cls.specs.params
    if params_cls is None:
        if params:
            raise UsageError(f"planner {name!r} takes no parameters (got {', '.join(sorted(params))})")
        return cls()
    known = cls.specs.param_names
    unknown = sorted(set(params) - known)
    if unknown:
        raise UsageError(f"planner.{unknown[0]}: unknown parameter for {name} (known: {', '.join(sorted(known))})")
    try:
        return cls(params_cls(**params))
    except (TypeError, ValueError) as exc:
        raise UsageError(f"planner {name}: {exc}") from None
