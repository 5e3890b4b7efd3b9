"""Biogeography-based optimisation (BBO) on grid paths, a baseline for mGSO.

Source: Simon, "Biogeography-based optimization", IEEE Trans. Evolutionary Computation 12(6), 2008, as
applied to UAV/UCAV path planning by Zhu and Duan, "Chaotic predator-prey biogeography-based optimization
approach for UCAV path planning", Aerospace Science and Technology 32, 2014 (its BBO core; the chaotic and
predator-prey extensions are not used). BBO is a continuous optimiser; as docs/algorithm.md ("Baselines, fairly")
asks, this one runs on mGSO's representation, cost, initial paths and operators (``SwarmContext``), with
the same evaluation count; only the control logic is BBO's.

Each generation (synchronous, against the previous population):
- Rank the habitats by cost (HSI), best first; habitat ranked i (0-based) has species count
  k = n - 1 - i of S_max = n - 1. Linear migration rates: immigration lambda = I (1 - k / S_max),
  emigration mu = E k / S_max (the best emigrates most and never immigrates).
- Mutation rate m = m_max (1 - P_k / P_max) from the steady-state species probabilities, which for these
  rates satisfy P_{k+1} / P_k = (I (S_max - k)) / (E (k + 1)) (Simon's birth-death model).
- Every habitat makes one new path: immigration (probability lambda) takes a segment from an emigrating
  habitat j, chosen by roulette on mu over j != i: Case 1 "move toward" j; mutation (probability m) is
  Case 2, applied after immigration when both occur. A habitat that neither immigrates nor mutates would
  cost no evaluation in Simon's scheme, so the draw is repeated until it does one or the other
  (conditioning on a change); with mGSO's budget every evaluation is then a new path.
- Elitism (Simon): the ``n_elite`` best habitats of the previous generation replace the worst new ones.

Variants, the same meaning as mGSO's: ``default`` applies the shared straightening local search to every
new path and lets Algorithm 2 slide along obstacles (``swarm.context_for``); ``paper`` does neither.

Parameters and their symbols:
    population habitats n, iterations generations, immigration_max maximum immigration rate I (Simon: 1),
    emigration_max maximum emigration rate E (1), m_max maximum mutation rate m_max (per habitat and
    generation; Simon's 0.01 is per real-valued SIV, and a path here migrates as one unit, so the default
    0.1 stands for about ten SIVs), n_elite elites kept (Simon: 2), nv_max NVNodes_max of Algorithm 2,
    n_tries connection attempts in Cases 1 and 2, local_search and slide (None = by variant), z_links,
    keep_direction_p: as in mGSO.
Evaluations: one per initial path and one per habitat and generation, n * (iter_max + 1) in all.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .base import PlannerSpecs
from .swarm import Path, SwarmContext, SwarmParams, SwarmPlanner


@dataclass(frozen=True)
class BBOParams(SwarmParams):
    immigration_max: float = 1.0
    emigration_max: float = 1.0
    m_max: float = 0.1
    n_elite: int = 2

    def __post_init__(self) -> None:
        super().__post_init__()
        for key in ("immigration_max", "emigration_max", "m_max", "keep_direction_p"):
            if not 0.0 <= getattr(self, key) <= 1.0:
                raise ValueError(f"{key} must lie in [0, 1]")
        if self.emigration_max <= 0:
            raise ValueError("emigration_max must be > 0")
        if not 0 <= self.n_elite < self.population:
            raise ValueError("n_elite must be >= 0 and smaller than population")


def migration_rates(n: int, immigration_max: float, emigration_max: float) -> tuple[np.ndarray, np.ndarray]:
    """(lambda, mu) by rank, best first: linear in the species count k = n - 1 - rank."""
    s_max = max(n - 1, 1)
    k = np.arange(n - 1, -1, -1, dtype=float)
    return immigration_max * (1.0 - k / s_max), emigration_max * k / s_max


def mutation_rates(n: int, immigration_max: float, emigration_max: float, m_max: float) -> np.ndarray:
    """m = m_max (1 - P_k / P_max) by rank, best first, from the steady-state species probabilities."""
    s_max = n - 1
    if s_max < 1:
        return np.full(n, m_max)
    logp = np.zeros(s_max + 1)
    for k in range(s_max):
        logp[k + 1] = logp[k] + np.log(immigration_max * (s_max - k) + 1e-300) - np.log(emigration_max * (k + 1))
    prob = np.exp(logp - logp.max())
    m_by_count = m_max * (1.0 - prob / prob.max())
    return m_by_count[np.arange(n - 1, -1, -1)]


def choose_emigrant(i: int, mu: np.ndarray, rng: np.random.Generator) -> int | None:
    """Roulette on the emigration rates of the other habitats (rank indices); None if none emigrates."""
    w = mu.copy()
    w[i] = 0.0
    if w.sum() <= 0:
        return None
    return int(rng.choice(len(w), p=w / w.sum()))


def draw_change(lam: float, m: float, rng: np.random.Generator) -> tuple[bool, bool]:
    """(immigrate, mutate), independent Bernoulli draws conditioned on at least one being true."""
    if lam <= 0 and m <= 0:
        return False, True
    while True:
        imm, mut = rng.random() < lam, rng.random() < m
        if imm or mut:
            return bool(imm), bool(mut)


@dataclass
class _Habitats:
    habitats: list[Path]
    costs: np.ndarray
    lam: np.ndarray
    mu: np.ndarray
    m: np.ndarray


class BBOPlanner(SwarmPlanner):
    """BBO on grid paths; see the module docstring."""

    name = "bbo"
    specs = PlannerSpecs(stochastic=True, iterative=True, params=BBOParams)

    def start(self, ctx: SwarmContext, p: BBOParams, paths: list[Path], costs: np.ndarray) -> _Habitats:
        lam, mu = migration_rates(p.population, p.immigration_max, p.emigration_max)
        m = mutation_rates(p.population, p.immigration_max, p.emigration_max, p.m_max)
        return _Habitats(paths, costs, lam, mu, m)

    def step(self, ctx: SwarmContext, p: BBOParams, s: _Habitats, t: int) -> None:
        """Rank the habitats; each immigrates from an emigrant (Case 1) and/or mutates; the elites survive."""
        rng, n = ctx.rng, p.population
        order = np.argsort(s.costs, kind="stable")
        ranked = [s.habitats[k] for k in order]
        ranked_costs = s.costs[order]
        new_paths, new_costs = [], np.empty(n)
        for i in range(n):
            imm, mut = draw_change(s.lam[i], s.m[i], rng)
            path = ranked[i]
            j = choose_emigrant(i, s.mu, rng) if imm else None
            if j is not None:
                path = ctx.toward(path, ranked[j])
            if mut or j is None:
                path = ctx.mutate(path)
            new_paths.append(path)
            new_costs[i] = ctx.cost(path)
        if p.n_elite:
            worst = np.argsort(new_costs, kind="stable")[n - p.n_elite:][::-1]
            for e, w in enumerate(worst):
                new_paths[w], new_costs[w] = ranked[e], ranked_costs[e]
        s.habitats, s.costs = new_paths, new_costs
