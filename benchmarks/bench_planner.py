"""Planner-core benchmark (issue 2): mGSO (both variants) against the exact optimum on the paper's maps.

Prints, for maps 1-3 at step 0.25 with population 25 and 40 iterations over 20 seeds: mGSO median and
worst cost, the optimum, their ratio and the time per run; then the optimum's time and peak memory at
steps 0.25 and 0.1. Each optimum run happens in a fresh process so that its peak RSS is its own.

    python benchmarks/bench_planner.py [--seeds 20] [--maps map1,map2,map3]
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import resource
import statistics
import time
from pathlib import Path

import numpy as np

from uavgso.pipeline import solve
from uavgso.problem import build_problem
from uavgso.mission_file import load_mission

MISSIONS = Path(__file__).resolve().parent.parent / "missions"


def _spec(name: str, step: float | None = None):
    spec = load_mission(MISSIONS / f"{name}.yaml")
    if step is not None:
        spec = spec.model_copy(update={"grid": spec.grid.model_copy(update={"step_m": step})})
    return spec


def _optimum_in_child(name: str, step: float, queue: mp.Queue) -> None:
    spec = _spec(name, step)
    problem = build_problem(spec)
    solve(_spec("map1", 0.5), "optimal")  # warm the compiled kernels on a small map
    base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    t = time.perf_counter()
    r = solve(spec, "optimal", problem=problem)
    dt = time.perf_counter() - t
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    queue.put((r.cost.total, r.cost.length_m, r.cost.turns, dt, peak / 1024, (peak - base) / 1024,
               problem.grid.n_points))


def optimum_run(name: str, step: float) -> tuple:
    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    p = ctx.Process(target=_optimum_in_child, args=(name, step, q))
    p.start()
    out = q.get(timeout=600)
    p.join()
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--maps", default="map1,map2,map3")
    args = ap.parse_args()
    maps = args.maps.split(",")
    print(f"mGSO vs optimum, step 0.25, population 25, 40 iterations, {args.seeds} seeds\n")
    print(f"{'map':6} {'variant':8} {'optimum':>8} {'median':>8} {'worst':>8} {'med/opt':>8} "
          f"{'worst/opt':>9} {'reached':>8} {'s/run':>7}")
    for name in maps:
        spec = _spec(name)
        problem = build_problem(spec)
        opt = solve(spec, "optimal", problem=problem).cost.total
        for variant in ("default", "paper"):
            solve(spec, "mgso", 0, problem, variant=variant, iterations=1)  # compile outside the timing
            costs, times, reached = [], [], 0
            for seed in range(args.seeds):
                t = time.perf_counter()
                r = solve(spec, "mgso", seed, problem, variant=variant, population=25, iterations=40)
                times.append(time.perf_counter() - t)
                costs.append(r.cost.total)
                reached += r.reached
            med, worst = statistics.median(costs), max(costs)
            print(f"{name:6} {variant:8} {opt:8.2f} {med:8.2f} {worst:8.2f} {med / opt:8.3f} {worst / opt:9.3f} "
                  f"{reached:>4}/{args.seeds:<3} {statistics.median(times):7.3f}")
    print("\nExact optimum (fresh process each): time excludes compilation; peak RSS of the whole process\n")
    print(f"{'map':6} {'step':>5} {'points':>10} {'cost':>8} {'length':>8} {'turns':>6} {'time s':>8} "
          f"{'peak MB':>8} {'+MB':>7}")
    for name in maps:
        for step in (0.25, 0.1):
            c, length, turns, dt, peak, delta, n = optimum_run(name, step)
            print(f"{name:6} {step:5.2f} {n:10d} {c:8.2f} {length:8.2f} {turns:6d} {dt:8.3f} {peak:8.0f} {delta:7.0f}")


if __name__ == "__main__":
    np.seterr(all="ignore")
    main()
