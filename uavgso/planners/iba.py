"""Improved bat algorithm (IBA) on grid paths, a baseline for mGSO.

Source: the bat algorithm of Yang, "A new metaheuristic bat-inspired algorithm" (NICSO 2010), in the
improved form applied to UAV/UCAV path planning by Wang et al. (Wang, Chu and Mirjalili, "Three-dimensional
path planning for UCAV using an improved bat algorithm", Aerospace Science and Technology, 2016; after
Wang et al., "A bat algorithm with mutation for UCAV path planning", 2012), which adds a DE-style mutation
between bats (x_r1 + F (x_r2 - x_r3)) to Yang's frequency, loudness and pulse-rate scheme. IBA is a
continuous optimiser; as docs/algorithm.md ("Baselines, fairly") asks, this one runs on mGSO's representation,
cost, initial paths and operators (``SwarmContext``), with the same evaluation count; only the control logic
is the bat algorithm's.

Each bat makes one candidate an iteration (one evaluation):
- With probability ``p_global``, the frequency move: f_i = f_min + (f_max - f_min) beta, beta ~ U(0, 1),
  is the share of the best path the bat copies (Yang's x_i + (x* - x_i) f_i, the velocity memory left
  out): Case 1 "move toward" the last ceil(f_i * len) cells of the best path, so that the bat keeps its
  own beginning and takes over the best's way to the goal for a share f_i of it (f_i = 1: all of it).
  (A prefix instead of the suffix was measured too: it reaches the goal less often in the paper variant.)
- Otherwise the improved algorithm's second offspring: if rand > r_i (pulse rate), a local solution around
  the best (Yang's x* + eps A): Case 2 mutation of the best path; else the DE-style mutation between bats:
  bat r1 moves (Case 1) toward the better of bats r2 and r3 (the difference x_r2 - x_r3 points from the
  worse to the better), r1, r2, r3 distinct and not i. Wang et al. evaluate both offspring and keep the
  better; with one evaluation per bat, one of them is drawn.
- Acceptance (Yang): the bat takes the candidate only if rand < A_i and it is better than the bat's
  current path; then A_i <- alpha A_i and r_i <- r0 (1 - exp(-gamma t)), t the iteration (from 1).
The best path x* is the best ever evaluated (as in Yang's code, also when a bat rejects it). Bats start
with A_i = A0 and r_i = r0.

Variants, the same meaning as mGSO's: ``default`` applies the shared straightening local search to every
new path and lets Algorithm 2 slide along obstacles (``swarm.context_for``); ``paper`` does neither.

Parameters and their symbols:
    population bats n, iterations iter_max, f_min / f_max frequency range f_min, f_max (as the share of the
    best copied, in [0, 1]), loudness0 initial loudness A_0 (Yang: 1), alpha loudness decay alpha (0.9),
    pulse_rate0 pulse rate r_0 (0.5), gamma pulse-rate growth gamma (0.9), p_global probability that a
    bat's candidate is the frequency move rather than the local/DE offspring, nv_max NVNodes_max of
    Algorithm 2, n_tries connection attempts in Cases 1 and 2, local_search and slide (None = by variant), z_links,
    keep_direction_p: as in mGSO.
Evaluations: one per initial path and one per bat and iteration, n * (iter_max + 1) in all.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .base import PlannerSpecs
from .swarm import Path, SwarmContext, SwarmParams, SwarmPlanner


@dataclass(frozen=True)
class IBAParams(SwarmParams):
    f_min: float = 0.0
    f_max: float = 1.0
    loudness0: float = 1.0
    alpha: float = 0.9
    pulse_rate0: float = 0.5
    gamma: float = 0.9
    p_global: float = 0.5

    def __post_init__(self) -> None:
        super().__post_init__()
        if not 0.0 <= self.f_min <= self.f_max <= 1.0:
            raise ValueError("need 0 <= f_min <= f_max <= 1 (the frequency is a share of the best path)")
        for key in ("alpha", "pulse_rate0", "p_global", "keep_direction_p"):
            if not 0.0 <= getattr(self, key) <= 1.0:
                raise ValueError(f"{key} must lie in [0, 1]")
        if self.loudness0 < 0 or self.gamma < 0:
            raise ValueError("loudness0 and gamma must be >= 0")


def best_share(best: Path, share: float) -> Path:
    """The last ceil(share * len) cells of the best path (at least two when it has them)."""
    k = max(2, math.ceil(share * len(best)))
    return best[max(0, len(best) - k):]


def pulse_rate(r0: float, gamma: float, t: int) -> float:
    """Yang's r_i(t) = r_i^0 (1 - exp(-gamma t))."""
    return r0 * (1.0 - math.exp(-gamma * t))


def de_partners(i: int, n: int, rng: np.random.Generator) -> tuple[int, int, int] | None:
    """Three distinct bats other than i (uniform), or None when there are too few."""
    if n < 4:
        return None
    others = np.delete(np.arange(n), i)
    r1, r2, r3 = rng.choice(others, 3, replace=False)
    return int(r1), int(r2), int(r3)


@dataclass
class _Bats:
    bats: list[Path]
    costs: np.ndarray
    loudness: np.ndarray
    pulse: np.ndarray


class IBAPlanner(SwarmPlanner):
    """Improved bat algorithm on grid paths; see the module docstring."""

    name = "iba"
    specs = PlannerSpecs(stochastic=True, iterative=True, params=IBAParams)

    def _candidate(self, i: int, bats: list[Path], costs: np.ndarray, pulse: float, ctx: SwarmContext,
                   rng: np.random.Generator) -> Path:
        p = self.params
        if rng.random() < p.p_global:
            f = p.f_min + (p.f_max - p.f_min) * rng.random()
            return ctx.toward(bats[i], best_share(ctx.best_path, f))
        if rng.random() > pulse:
            return ctx.mutate(ctx.best_path)
        partners = de_partners(i, len(bats), rng)
        if partners is None:
            return ctx.mutate(bats[i])
        r1, r2, r3 = partners
        return ctx.toward(bats[r1], bats[r2] if costs[r2] <= costs[r3] else bats[r3])

    def start(self, ctx: SwarmContext, p: IBAParams, paths: list[Path], costs: np.ndarray) -> _Bats:
        return _Bats(paths, costs, np.full(p.population, p.loudness0), np.full(p.population, p.pulse_rate0))

    def step(self, ctx: SwarmContext, p: IBAParams, s: _Bats, t: int) -> None:
        """Each bat proposes a candidate; it is kept when better and the bat is loud enough (Yang's t is 1-based)."""
        rng = ctx.rng
        for i in range(p.population):
            new = self._candidate(i, s.bats, s.costs, s.pulse[i], ctx, rng)
            c = ctx.cost(new)
            if rng.random() < s.loudness[i] and c < s.costs[i]:
                s.bats[i], s.costs[i] = new, c
                s.loudness[i] *= p.alpha
                s.pulse[i] = pulse_rate(p.pulse_rate0, p.gamma, t + 1)
