"""One interface for every planner: ``planner.solve(problem, rng) -> PlanResult``, and a registry by name.

Like scipy.optimize's result objects, a PlanResult carries the status, the path, the cost breakdown, the
number of cost evaluations, the best-cost history per iteration, the elapsed time and the parameters used,
and it is truthy when a path reaching the goal was found.
"""

from __future__ import annotations

import dataclasses
import importlib
import time
from dataclasses import dataclass, field
from enum import Enum
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from ..cost import CostBreakdown, path_cost
from ..errors import UsageError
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


class Planner(Protocol):
    """What every planner provides. Constructors only store parameters."""

    name: str
    variant: str

    def solve(self, problem: PlanningProblem, rng: np.random.Generator) -> PlanResult: ...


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


def planner_class(name: str) -> type:
    try:
        module, cls = PLANNERS[name].split(":")
    except KeyError:
        raise UsageError(f"unknown planner {name!r} (known: {', '.join(sorted(PLANNERS))})") from None
    return getattr(importlib.import_module(module), cls)


def make_planner(name: str, **params: Any) -> Planner:
    """Instantiate a planner by name; unknown or ill-typed parameters are a one-line UsageError."""
    cls = planner_class(name)
    params_cls = getattr(cls, "Params", None)
    if params_cls is None:
        if params:
            raise UsageError(f"planner {name!r} takes no parameters (got {', '.join(sorted(params))})")
        return cls()
    known = {f.name for f in dataclasses.fields(params_cls)}
    unknown = sorted(set(params) - known)
    if unknown:
        raise UsageError(f"planner.{unknown[0]}: unknown parameter for {name} (known: {', '.join(sorted(known))})")
    try:
        return cls(params_cls(**params))
    except (TypeError, ValueError) as exc:
        raise UsageError(f"planner {name}: {exc}") from None
