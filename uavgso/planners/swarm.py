"""What every swarm planner shares: one template for a run, the compiled grid views, the path operators bound
to one problem and RNG, cost evaluation with an evaluation counter, the global best, and path distances.

mGSO, PSO, IBA and BBO differ only in their control logic; :class:`SwarmPlanner` gives them the same
representation (flat-index cell lists from the start), the same cost, the same initial population and
operators, and the same run: ``start`` (the planner's state around the evaluated initial population),
``step`` once per iteration until the :class:`~uavgso.planners.base.Termination` condition holds, and the
result (the best path any evaluation found, its history per iteration).
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, replace
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from ..cost import cost_terms
from ..problem import PlanningProblem
from . import paths as ops
from .base import PlanResult, PlannerSpecs, Termination, make_result

Path = NDArray[np.int64]

# The memory estimate of a swarm's working set (SwarmPlanner.working_set_bytes), per path cell, member,
# pair of members and iteration: three int64 copies of each member's path (current, new, and a personal
# best or an elite) and its cells as float64 ENU points when distances are measured; the memoised
# local-search results (key and value, at most LS_CACHE_PER_MEMBER per member, LS_CACHE_MIN in all);
# object headers and per-member arrays; one float of best-cost history per iteration.
PATH_BYTES_PER_CELL = 3 * 8 + 3 * 8
MEMBER_OVERHEAD_BYTES = 512
LS_CACHE_PER_MEMBER, LS_CACHE_MIN = 4, 1024
HISTORY_BYTES_PER_ITERATION = 32


def ls_cache_entries(population: int) -> int:
    """How many local-search results a swarm of ``population`` memoises (the oldest go first)."""
    return max(LS_CACHE_MIN, LS_CACHE_PER_MEMBER * population)


@dataclass(frozen=True)
class SwarmParams:
    """What every swarm planner takes: budget, variant and the shared operators' options.

    population n, iterations iter_max, variant ``default`` (local search and sliding walks on) or ``paper``
    (the algorithms as written), nv_max NVNodes_max of Algorithm 2, n_tries connection attempts in Cases 1
    and 2, local_search / slide (None = by variant), z_links (Z-shaped links in the local search),
    keep_direction_p (probability that Algorithm 2 repeats a viable previous move; 0 in the paper).
    """

    population: int = 25
    iterations: int = 40
    variant: str = "default"
    nv_max: int = 100
    n_tries: int = 10
    local_search: bool | None = None
    slide: bool | None = None
    z_links: bool = True
    keep_direction_p: float = 0.0

    def __post_init__(self) -> None:
        if self.variant not in ("default", "paper"):
            raise ValueError(f"variant must be 'default' or 'paper', not {self.variant!r}")
        if self.population < 1 or self.iterations < 0:
            raise ValueError("population must be >= 1 and iterations >= 0")
        if not 0.0 <= self.keep_direction_p <= 1.0:
            raise ValueError("keep_direction_p must lie in [0, 1]")

    def resolved(self):
        """A copy with the variant's defaults filled in for the options left at None."""
        default = self.variant == "default"
        return replace(self, local_search=default if self.local_search is None else self.local_search,
                       slide=default if self.slide is None else self.slide)


class SwarmPlanner:
    """Base of the swarm planners: stores its parameters (constructors do nothing else) and runs the template.

    A subclass sets ``name`` and ``specs`` (with its ``Params``), and defines :meth:`start` and :meth:`step`.
    """

    name: str
    specs: ClassVar[PlannerSpecs] = PlannerSpecs(stochastic=True, iterative=True, params=SwarmParams)
    pair_bytes: float = 0.0  # memory per pair of members (mGSO's distance matrices)

    def __init__(self, params: SwarmParams | None = None) -> None:
        self.params = params if params is not None else self.specs.params()  # type: ignore[misc]

    @property
    def variant(self) -> str:
        return self.params.variant

    def start(self, ctx: "SwarmContext", p: Any, paths: list[Path], costs: NDArray[np.float64]) -> Any:
        """The planner's state around the initial population (``paths``, evaluated as ``costs``)."""
        raise NotImplementedError

    def step(self, ctx: "SwarmContext", p: Any, state: Any, t: int) -> None:
        """Iteration ``t`` (0-based): move the population in ``state``, evaluating each new path once."""
        raise NotImplementedError

    def solve(self, problem: PlanningProblem, rng: np.random.Generator,
              until: Termination | None = None) -> PlanResult:
        started = time.perf_counter()
        p = self.params.resolved()
        ctx = context_for(problem, rng, p)
        paths = [ctx.initial_path() for _ in range(p.population)]
        state = self.start(ctx, p, paths, np.array([ctx.cost(x) for x in paths]))
        until = until or Termination()
        history: list[float] = []
        while not until.stops(len(history), started, p.iterations):
            self.step(ctx, p, state, len(history))
            history.append(ctx.best_cost)
        return make_result(self, problem, ctx.best_path, seed=None, evaluations=ctx.evaluations,
                           history=history, started=started, params=asdict(p))

    def working_set_bytes(self, problem: PlanningProblem) -> float:
        """An estimate of the memory :meth:`solve` holds beyond the grid (constants above), for the memory
        guard: paths as long as Algorithm 2's walk can make them, per member, pair and iteration."""
        p = self.params
        walk = int(np.abs(np.asarray(problem.goal_idx) - np.asarray(problem.start_idx)).sum()) + 2 * p.nv_max + 4
        cells = float(min(problem.grid.n_points, walk))
        members, pairs = float(p.population), float(p.population) ** 2
        cache = ls_cache_entries(p.population) * (2 * 8 * cells + MEMBER_OVERHEAD_BYTES)
        return (members * (PATH_BYTES_PER_CELL * cells + MEMBER_OVERHEAD_BYTES) + cache + pairs * self.pair_bytes
                + (p.iterations + 1.0) * HISTORY_BYTES_PER_ITERATION)


def context_for(problem: PlanningProblem, rng: np.random.Generator, p: SwarmParams) -> "SwarmContext":
    """The operators configured by a swarm planner's parameters (see SwarmParams)."""
    p = p.resolved()
    return SwarmContext(problem, rng, local_search=bool(p.local_search), slide=bool(p.slide), z_links=p.z_links,
                        nv_max=p.nv_max, keep_p=p.keep_direction_p, n_tries=p.n_tries,
                        ls_cache_entries=ls_cache_entries(p.population))


class SwarmContext:
    def __init__(self, problem: PlanningProblem, rng: np.random.Generator, *, local_search: bool,
                 nv_max: int = 100, keep_p: float = 0.0, slide: bool = False, n_tries: int = 10,
                 ls_passes: int = 3, z_links: bool = True, ls_cache_entries: int = LS_CACHE_MIN) -> None:
        g = problem.grid
        self.problem = problem
        self.rng = rng
        self.free = np.ascontiguousarray(~g.blocked.ravel())
        self.shape = np.array(g.shape, np.int64)
        self.step = np.ascontiguousarray(g.step, np.float64)
        self.threat = np.ascontiguousarray(g.threat.ravel())
        self.weights = problem.weights.as_array()
        self.goal_idx = np.asarray(problem.goal_idx, np.int64)
        self.start = problem.start_flat
        self.goal = problem.goal_flat
        self.mark = np.full(g.n_points, -1, np.int32)
        self.local_search = local_search
        self.ls_passes = ls_passes
        self._ls_cache: dict[bytes, Path] = {}
        self._ls_cache_entries = ls_cache_entries
        self.z_links = z_links
        self.nv_max = nv_max
        self.keep_p = keep_p
        self.slide = slide
        self.n_tries = n_tries
        self.evaluations = 0
        self._dist_cache: tuple[list[Path], NDArray[np.float64]] | None = None
        self.best_cost = np.inf
        self.best_path: Path = np.array([self.start], np.int64)

    def _finish(self, path: Path) -> Path:
        """Apply the local search (default variants) to a new path; results are memoised per path (the
        newest ``ls_cache_entries``: the local search is deterministic, so forgetting costs time only)."""
        if not self.local_search:
            return path
        key = path.tobytes()
        hit = self._ls_cache.get(key)
        if hit is not None:
            return hit
        for _ in range(self.ls_passes):
            new = ops.remove_loops(ops.straighten(path, self.free, self.shape, self.step, self.weights,
                                                  self.threat, self.z_links), self.mark)
            if len(new) == len(path) and np.array_equal(new, path):
                break
            path = new
        if len(self._ls_cache) >= self._ls_cache_entries:
            del self._ls_cache[next(iter(self._ls_cache))]
        self._ls_cache[key] = path
        return path

    def walk(self, src: int, dst: int) -> Path:
        return ops.guided_walk(self.free, self.shape, src, dst, self.nv_max, self.keep_p, self.slide, self.rng, self.mark)

    def initial_path(self) -> Path:
        """Algorithm 2 from start to goal."""
        return self._finish(self.walk(self.start, self.goal))

    def toward(self, pi: Path, pj: Path) -> Path:
        """Case 1: move path i toward the better path j."""
        return self._finish(ops.crossover(pi, pj, self.free, self.shape, self.start, self.goal, self.nv_max,
                                          self.keep_p, self.slide, self.n_tries, self.rng, self.mark))

    def mutate(self, pi: Path) -> Path:
        """Case 2: mutation through a random free cell."""
        return self._finish(ops.mutate(pi, self.free, self.shape, self.goal, self.nv_max, self.keep_p,
                                       self.slide, self.n_tries, self.rng, self.mark))

    def cost(self, path: Path) -> float:
        """Total cost of a path; counts one evaluation and tracks the global best."""
        c = float(cost_terms(path, self.shape, self.step, self.goal_idx, self.weights, self.threat)[0])
        self.evaluations += 1
        if c < self.best_cost:
            self.best_cost = c
            self.best_path = path
        return c

    def points(self, path: Path) -> NDArray[np.float64]:
        idx = np.column_stack(np.unravel_index(path, self.problem.grid.shape))
        return self.problem.grid.point(idx)

    def distances(self, swarm: list[Path], kind: str) -> NDArray[np.float64]:
        """Pairwise path distances d_ij in metres; pairs of paths unchanged since the last call are reused."""
        if kind == "endpoint":
            ends = np.array([self.points(p[-1:])[0] for p in swarm])
            return np.linalg.norm(ends[:, None, :] - ends[None, :, :], axis=2)
        n = len(swarm)
        known = np.full((n, n), -1.0)
        np.fill_diagonal(known, 0.0)
        prev = self._dist_cache
        if prev is not None and len(prev[0]) == n:
            same = np.array([a is b for a, b in zip(prev[0], swarm)])
            keep = same[:, None] & same[None, :]
            known[keep] = prev[1][keep]
        offsets = np.zeros(n + 1, np.int64)
        offsets[1:] = np.cumsum([len(p) for p in swarm])
        pts = self.points(np.concatenate(swarm))
        d = ops.hausdorff_matrix(np.ascontiguousarray(pts), offsets, known)
        self._dist_cache = (list(swarm), d)
        return d
