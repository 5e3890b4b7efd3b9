"""Benchmark of the exact planner (``optimal``) and the length-only ``dijkstra`` baseline.

For each mission and grid step: the optimum (total, fuel, turns, length), the best solve time of a few runs
after a warm-up run (so the one-time numba compile, cached on disk, is excluded), the process's peak RSS
after the optimal runs, and each dijkstra tie-break's cost / optimum (``random``: median and range over
seeds). Every case runs in a fresh subprocess so peak memory is its own.

    python benchmarks/bench_optimal.py            # all cases
    python benchmarks/bench_optimal.py --case map1 0.1
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

MISSIONS = Path(__file__).resolve().parents[1] / "missions"
CASES: list[tuple[str, float | None]] = (
    [(m, s) for m in ("map1", "map2", "map3") for s in (0.5, 0.25, 0.1)]
    + [(f"map{i}-paper-profile", None) for i in (1, 2, 3)]
    + [("map2-fig7", 0.25), ("threats2d", 0.25), ("threats2d", None)]
)
TARGETS = {("map1", 0.25): (0.5, None), ("map1", 0.1): (3.0, 1.5 * 2**30)}  # (seconds, peak bytes)
RANDOM_SEEDS = range(10)
REPEATS = 3


def _peak_rss_bytes() -> int:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # Linux reports KiB


def run_case(name: str, step: float | None) -> dict:
    """Solve one case in this process; return its numbers."""
    from uavgso.planners.base import make_planner
    from uavgso.problem import build_problem
    from uavgso.spec import GridSpec
    from uavgso.mission_file import load_mission

    spec = load_mission(MISSIONS / f"{name}.yaml")
    if step is not None:
        spec = spec.model_copy(update={"grid": GridSpec(step_m=step)})
    problem = build_problem(spec)
    rss_problem = _peak_rss_bytes()
    optimal = make_planner("optimal")
    res = optimal.solve(problem, np.random.default_rng(0))  # warm-up: loads the cached kernels
    times = []
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        res = optimal.solve(problem, np.random.default_rng(0))
        times.append(time.perf_counter() - t0)
    out = {"name": name, "step": list(problem.grid.step), "shape": list(problem.grid.shape),
           "total": res.cost.total, "fuel": res.cost.fuel, "turns": res.cost.turns,
           "length_m": res.cost.length_m, "threat_m": res.cost.threat, "settled": res.evaluations,
           "time_s": min(times), "peak_rss": _peak_rss_bytes(), "rss_before_solve": rss_problem}
    ratios = {}
    for tb in ("first", "fewest_turns"):
        planner = make_planner("dijkstra", tie_break=tb)
        planner.solve(problem, np.random.default_rng(0))
        t0 = time.perf_counter()
        r = planner.solve(problem, np.random.default_rng(0))
        ratios[tb] = {"ratio": r.cost.total / res.cost.total, "total": r.cost.total, "turns": r.cost.turns,
                      "time_s": time.perf_counter() - t0}
    planner = make_planner("dijkstra", tie_break="random")
    rr = [planner.solve(problem, np.random.default_rng(s)).cost.total / res.cost.total for s in RANDOM_SEEDS]
    ratios["random"] = {"ratio": float(np.median(rr)), "min": min(rr), "max": max(rr)}
    out["dijkstra"] = ratios
    return out


def _fmt_step(step: list[float]) -> str:
    return f"{step[0]:g}" if len(set(step)) == 1 else "/".join(f"{s:g}" for s in step)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", nargs=2, metavar=("MISSION", "STEP"), help="one case; STEP 'native' = the file's")
    args = ap.parse_args()
    if args.case:
        name, step = args.case
        print(json.dumps(run_case(name, None if step == "native" else float(step))))
        return
    # compile (or load) every kernel specialisation once, outside the measured subprocesses
    subprocess.run([sys.executable, __file__, "--case", "map2", "0.5"], check=True, capture_output=True)
    print(f"{'mission':20s} {'step':>11s} {'states':>9s} {'total':>8s} {'fuel':>8s} {'turns':>5s} "
          f"{'length':>7s} {'threat':>6s} {'time s':>7s} {'peak MB':>8s} | "
          f"{'first':>6s} {'fewest':>6s} {'random median [min-max]'}  (dijkstra cost / optimum)")
    failures = []
    for name, step in CASES:
        proc = subprocess.run([sys.executable, __file__, "--case", name, "native" if step is None else str(step)],
                              check=True, capture_output=True, text=True)
        r = json.loads(proc.stdout.strip().splitlines()[-1])
        d = r["dijkstra"]
        print(f"{name:20s} {_fmt_step(r['step']):>11s} {r['settled']:9d} {r['total']:8.2f} {r['fuel']:8.2f} "
              f"{r['turns']:5d} {r['length_m']:7.2f} {r['threat_m']:6.2f} {r['time_s']:7.3f} {r['peak_rss'] / 2**20:8.0f} | "
              f"{d['first']['ratio']:6.3f} {d['fewest_turns']['ratio']:6.3f} "
              f"{d['random']['ratio']:6.3f} [{d['random']['min']:.3f}-{d['random']['max']:.3f}]")
        limit = TARGETS.get((name, step))
        if limit:
            t_max, mem_max = limit
            if r["time_s"] >= t_max or (mem_max is not None and r["peak_rss"] >= mem_max):
                failures.append(f"{name} step {step}: {r['time_s']:.3f} s, {r['peak_rss'] / 2**20:.0f} MB")
    for (name, step), (t_max, mem_max) in TARGETS.items():
        mem = f" and {mem_max / 2**30:.1f} GB peak" if mem_max else ""
        print(f"target {name} step {step}: under {t_max} s{mem}")
    print("targets: " + ("MISSED " + "; ".join(failures) if failures else "all met"))


if __name__ == "__main__":
    main()
