"""Regenerate the figures in docs/images/ (issue 6): one command, deterministic seeds.

Writes, for the shipped missions with their own planner settings (mGSO, population 25, 40 iterations,
seed 1; the threat map with 100 x 100 as in the paper):

- ``map1.png``, ``map2.png``, ``map3.png``, ``map2-fig7.png``: the plan figure (3D view, projections,
  speed / acceleration / clearance over time), as the paper's Figs. 4, 6 and 7;
- ``threats2d.png``: the 2D radar-threat map, top view (the paper's Fig. 3);
- ``history-map1.png`` ... ``history-map3.png``: best cost per iteration of mGSO (both variants) and the
  PSO / BBO / IBA baselines over ``--seeds`` seeds, with Dijkstra and the exact optimum as reference lines
  (the paper's Fig. 9).

    python benchmarks/make_images.py [--out docs/images] [--seeds 10] [--format png]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MISSIONS = ROOT / "missions"
PLAN_MAPS = ("map1", "map2", "map3", "map2-fig7", "threats2d")
HISTORY_MAPS = ("map1", "map2", "map3")
# The paper's Fig. 9 compares mGSO with PSO, BBO and IBA; baselines not (yet) registered are skipped.
HISTORY_PLANNERS = ("mgso:default", "mgso:paper", "pso", "bbo", "iba", "dijkstra", "optimal")


def plan_image(name: str, out_dir: Path, fmt: str) -> Path:
    """The plan figure of one mission with its own planner settings."""
    from uavgso import plot
    from uavgso.pipeline import run_pipeline
    from uavgso.mission_file import load_mission

    fig = plot.plan_figure(run_pipeline(load_mission(MISSIONS / f"{name}.yaml")))
    return plot.save_figure(fig, out_dir / f"{name}.{fmt}")


def history_image(name: str, out_dir: Path, fmt: str, seeds: int) -> Path:
    """The convergence chart of one map: mGSO variants over seeds, Dijkstra and the optimum as lines."""
    from uavgso import plot
    from uavgso.planners.base import PLANNERS
    from uavgso.mission_file import load_mission

    spec = load_mission(MISSIONS / f"{name}.yaml")
    base = spec.planner.seed
    entries = [e for e in HISTORY_PLANNERS if e.partition(":")[0] in PLANNERS]
    runs = plot.collect_histories(spec, entries, list(range(base, base + seeds)))
    return plot.save_figure(plot.history_figure(spec, runs), out_dir / f"history-{name}.{fmt}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "images", help="output directory")
    ap.add_argument("--seeds", type=int, default=10, help="seeds per mGSO variant in the history charts")
    ap.add_argument("--format", choices=("png", "svg", "pdf"), default="png")
    args = ap.parse_args(argv)

    import matplotlib

    matplotlib.use("Agg")
    args.out.mkdir(parents=True, exist_ok=True)
    jobs = [(plan_image, (n, args.out, args.format)) for n in PLAN_MAPS]
    jobs += [(history_image, (n, args.out, args.format, args.seeds)) for n in HISTORY_MAPS]
    for fn, fn_args in jobs:
        t = time.perf_counter()
        path = fn(*fn_args)
        print(f"wrote {path.relative_to(ROOT) if path.is_relative_to(ROOT) else path} "
              f"({path.stat().st_size / 1024:.0f} KiB, {time.perf_counter() - t:.1f} s)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
