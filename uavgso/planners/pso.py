"""Particle swarm optimisation (PSO) on grid paths, a baseline for mGSO.

Source: Kennedy and Eberhart, "Particle swarm optimization" (Proc. IEEE ICNN 1995), with the inertia
weight of Shi and Eberhart, "A modified particle swarm optimizer" (IEEE CEC 1998), decreasing linearly over
the run as they recommend. PSO is a continuous optimiser; as docs/algorithm.md ("Baselines, fairly") asks, this one
runs on mGSO's representation (cell lists from the start), cost, initial paths (Algorithm 2) and operators
(``SwarmContext``), with the same evaluation count; only the control logic is PSO's.

The velocity v <- w v + c1 r1 (pbest - x) + c2 r2 (gbest - x) has three terms; on paths, each particle
makes one move an iteration, drawn with probabilities proportional to the three terms' weights
(w, c1 r1, c2 r2), r1, r2 ~ U(0, 1) drawn afresh per particle and iteration:
- inertia (w): the particle keeps its own path and perturbs it: Case 2 mutation;
- cognitive (c1 r1): Case 1 "move toward" its personal best;
- social (c2 r2): Case 1 "move toward" the swarm's best (gbest PSO).
A pull toward a best the particle already sits on is zero (x - x = 0), so that term's weight is 0 then.
A particle always takes its new position (no acceptance test); its personal best and the swarm's best are
the memory, as in PSO. Updates are synchronous: gbest is that of the previous iteration.

Variants, the same meaning as mGSO's: ``default`` applies the shared straightening local search to every
new path and lets Algorithm 2 slide along obstacles (``swarm.context_for``); ``paper`` does neither.

Parameters and their symbols:
    population swarm size n, iterations iter_max, w_start / w_end inertia weight w at the first / last
    iteration (Shi and Eberhart: 0.9 -> 0.4; equal values give a constant w), c1 cognitive coefficient
    c_1, c2 social coefficient c_2 (Kennedy and Eberhart: 2, 2), nv_max NVNodes_max of Algorithm 2,
    n_tries connection attempts in Cases 1 and 2, local_search: apply the straightening local search to
    every new path (None = by variant), slide, z_links, keep_direction_p: as in mGSO.
Evaluations: one per initial path and one per particle move, n * (iter_max + 1) in all.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .base import PlannerSpecs
from .swarm import Path, SwarmContext, SwarmParams, SwarmPlanner


@dataclass(frozen=True)
class PSOParams(SwarmParams):
    w_start: float = 0.9
    w_end: float = 0.4
    c1: float = 2.0
    c2: float = 2.0

    def __post_init__(self) -> None:
        super().__post_init__()
        if min(self.w_start, self.w_end, self.c1, self.c2) < 0 or self.w_start + self.w_end <= 0:
            raise ValueError("w_start, w_end, c1 and c2 must be >= 0, and w not always 0")


def inertia_weight(t: int, iterations: int, w_start: float, w_end: float) -> float:
    """Linearly decreasing inertia weight at iteration t (0-based), Shi and Eberhart (1998)."""
    return w_start + (w_end - w_start) * t / max(iterations - 1, 1)


def move_weights(w: float, c1: float, c2: float, r1: float, r2: float, at_pbest: bool,
                 at_gbest: bool) -> np.ndarray:
    """Weights of (inertia, toward pbest, toward gbest); a pull toward the point itself is zero."""
    return np.array([w, 0.0 if at_pbest else c1 * r1, 0.0 if at_gbest else c2 * r2])


@dataclass
class _Particles:
    xs: list[Path]
    costs: np.ndarray
    pbest: list[Path]
    pcost: np.ndarray


class PSOPlanner(SwarmPlanner):
    """PSO on grid paths; see the module docstring."""

    name = "pso"
    specs = PlannerSpecs(stochastic=True, iterative=True, params=PSOParams)

    def start(self, ctx: SwarmContext, p: PSOParams, paths: list[Path], costs: np.ndarray) -> _Particles:
        return _Particles(paths, costs, list(paths), costs.copy())

    def step(self, ctx: SwarmContext, p: PSOParams, s: _Particles, t: int) -> None:
        """Each particle moves by inertia (mutation), toward its own best or toward the swarm's best.
        The inertia schedule runs over the ``iterations`` parameter (a time budget may stop it sooner)."""
        rng = ctx.rng
        w = inertia_weight(t, p.iterations, p.w_start, p.w_end)
        gbest = s.pbest[int(np.argmin(s.pcost))]
        for i in range(p.population):
            r1, r2 = rng.random(2)
            weights = move_weights(w, p.c1, p.c2, r1, r2, np.array_equal(s.xs[i], s.pbest[i]),
                                   np.array_equal(s.xs[i], gbest))
            move = int(rng.choice(3, p=weights / weights.sum()))
            if move == 0:
                new = ctx.mutate(s.xs[i])
            elif move == 1:
                new = ctx.toward(s.xs[i], s.pbest[i])
            else:
                new = ctx.toward(s.xs[i], gbest)
            c = ctx.cost(new)
            s.xs[i], s.costs[i] = new, c
            if c < s.pcost[i]:
                s.pbest[i], s.pcost[i] = new, c
