"""Modified glowworm swarm optimisation (mGSO) for 3-D grid path planning.

Source: Pandey, Pandey, Bansal, "Three-dimensional path planning for unmanned aerial vehicles using
glowworm swarm optimization algorithm" (Algorithm 3, eqs. 5-9, Sect. 3.3), on the GSO of Krishnanand and
Ghose (2009). Readings of the paper's gaps and typos follow docs/algorithm.md ("Readings of the paper");
each is a parameter here.

Two named variants, both first-class:
- ``paper``: the algorithm as written (Algorithm 2 paths, Case 1 crossover / Case 2 mutation).
- ``default``: the same, plus the straightening local search (``paths.straighten``) applied to every new
  path, which the paper's Sect. 4.3 ("GSO with heuristic search and genetic operators") leaves open;
  elitist acceptance (a moved glowworm replaces the old one only if it is no worse): without it the swarm
  loses its arrivals on Map 2, where Algorithm 2 alone almost never reaches the goal; and sliding
  non-viable moves in Algorithm 2 (``paths.guided_walk``), without which walks rarely get round obstacles
  wider than a few cells (the large generated scenario). The baselines' default variants share the local
  search and the sliding walk (``swarm.context_for``); elitism is mGSO's own.

Parameters and their symbols:
    population n, iterations iter_max, l0 initial luciferin l_0, rho luciferin decay ρ (eq. 5),
    gamma luciferin enhancement γ (eq. 5), r0 initial range r_0 (m), r_s range boundary r_s (m, eq. 9),
    beta range constant β (eq. 9), n_t desired neighbour count n_t (eq. 9; not given, GSO uses 5),
    nv_max NVNodes_max of Algorithm 2, n_tries connection attempts in Cases 1 and 2,
    distance: path distance d_ij in eq. 7 ("hausdorff": symmetric Hausdorff distance between the paths'
    points in metres; "endpoint": distance between the paths' last points, the authors' code),
    elitist: keep the better of old and moved glowworm (not in the paper; None = by variant),
    local_search: apply ``straighten`` to every new path (None = by variant), slide: sliding non-viable
    moves in Algorithm 2 (None = by variant), z_links: let the local search use Z-shaped links too,
    keep_direction_p: probability that Algorithm 2 repeats its previous move when that move is viable
    (0 in the paper). The options shared by every swarm planner live in ``swarm.SwarmParams``.
Luciferin uses J = -C (GSO maximises J, the planner minimises C); l0 and gamma cancel out of every
comparison, so only rho and the ordering of costs matter. Phases are synchronous: all luciferins, then all
moves against that snapshot, then all ranges. The global best is kept apart from the swarm.
Evaluations: one per initial path and one per moved glowworm, n * (iter_max + 1) in all.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .base import PlannerSpecs
from .swarm import Path, SwarmContext, SwarmParams, SwarmPlanner


@dataclass(frozen=True)
class MGSOParams(SwarmParams):
    l0: float = 25.0
    rho: float = 0.4
    gamma: float = 0.6
    r0: float = 5.0
    r_s: float = 50.2
    beta: float = 0.5
    n_t: int = 5
    distance: str = "hausdorff"
    elitist: bool | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.distance not in ("hausdorff", "endpoint"):
            raise ValueError(f"distance must be 'hausdorff' or 'endpoint', not {self.distance!r}")
        if not 0.0 <= self.rho <= 1.0:
            raise ValueError("rho must lie in [0, 1]")

    def resolved(self) -> "MGSOParams":
        """Also elitism follows the variant when left at None."""
        p = super().resolved()
        return replace(p, elitist=p.variant == "default" if p.elitist is None else p.elitist)


def update_luciferin(luciferin: np.ndarray, costs: np.ndarray, rho: float, gamma: float) -> np.ndarray:
    """Eq. 5 with J = -C: l_i(t) = (1 - rho) l_i(t-1) + gamma J(x_i)."""
    return (1.0 - rho) * luciferin + gamma * (-costs)


def neighbours(i: int, dist: np.ndarray, ranges: np.ndarray, luciferin: np.ndarray) -> np.ndarray:
    """Eq. 7: N_i = {j : d_ij < r_d^i and l_i < l_j}."""
    return np.flatnonzero((dist[i] < ranges[i]) & (luciferin > luciferin[i]))


def movement_probabilities(i: int, nbrs: np.ndarray, luciferin: np.ndarray) -> np.ndarray:
    """Eq. 6: p_ij = (l_j - l_i) / sum_k (l_k - l_i) over the neighbours."""
    w = luciferin[nbrs] - luciferin[i]
    return w / w.sum()


def choose_neighbour(i: int, nbrs: np.ndarray, luciferin: np.ndarray, rng: np.random.Generator) -> int:
    """Roulette selection by eq. 6."""
    cum = np.cumsum(movement_probabilities(i, nbrs, luciferin))
    return int(nbrs[min(int(np.searchsorted(cum, rng.random(), side="right")), len(nbrs) - 1)])


def update_ranges(ranges: np.ndarray, counts: np.ndarray, beta: float, n_t: int, r_s: float) -> np.ndarray:
    """Eq. 9: r_d = min(r_s, max(0, r_d + beta (n_t - |N_i|)))."""
    return np.minimum(r_s, np.maximum(0.0, ranges + beta * (n_t - counts)))


@dataclass
class _Glowworms:
    swarm: list[Path]
    costs: np.ndarray
    luciferin: np.ndarray
    ranges: np.ndarray


class MGSOPlanner(SwarmPlanner):
    """mGSO; see the module docstring."""

    name = "mgso"
    specs = PlannerSpecs(stochastic=True, iterative=True, params=MGSOParams)
    pair_bytes = 40.0  # distances(): known, d and the previous d (float64), masks, endpoint differences

    def start(self, ctx: SwarmContext, p: MGSOParams, paths: list[Path], costs: np.ndarray) -> _Glowworms:
        return _Glowworms(paths, costs, np.full(p.population, p.l0), np.full(p.population, p.r0))

    def step(self, ctx: SwarmContext, p: MGSOParams, s: _Glowworms, t: int) -> None:
        """Algorithm 3, one iteration: luciferin, then every move against that snapshot, then the ranges."""
        n = p.population
        s.luciferin = update_luciferin(s.luciferin, s.costs, p.rho, p.gamma)
        dist = ctx.distances(s.swarm, p.distance)
        counts = np.zeros(n)
        moved, moved_costs = [], np.empty(n)
        for i in range(n):
            nbrs = neighbours(i, dist, s.ranges, s.luciferin)
            counts[i] = len(nbrs)
            if len(nbrs):
                new = ctx.toward(s.swarm[i], s.swarm[choose_neighbour(i, nbrs, s.luciferin, ctx.rng)])
            else:
                new = ctx.mutate(s.swarm[i])
            c = ctx.cost(new)
            if p.elitist and c > s.costs[i]:
                new, c = s.swarm[i], s.costs[i]
            moved.append(new)
            moved_costs[i] = c
        s.swarm, s.costs = moved, moved_costs
        s.ranges = update_ranges(s.ranges, counts, p.beta, p.n_t, p.r_s)
