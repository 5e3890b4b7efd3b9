"""Scaling and parameter study: time and peak memory against grid size, and the paper's Sect. 4.4.

    python benchmarks/scale.py                         # both studies, Markdown on stdout
    python benchmarks/scale.py --markdown docs/scale.md --seeds 5 --jobs 2
    python benchmarks/scale.py --grid-only             # or --params-only
    python benchmarks/scale.py --quick                 # small smoke run

Grid study: mgso (default and paper variants; population 25, 40 iterations) and optimal on map 1 at grid
steps 0.5, 0.25 and 0.1 m and on the ``large`` scenario (200 x 200 x 50 m at 1 m, seed 0). Each case runs in a
fresh subprocess (``--case``), so its peak resident memory (ru_maxrss) is its own; the compiled kernels are
loaded by a warm-up first, so times are solve times. Reported: grid points, time to build the problem,
median solve time over seeds, the process's peak RSS and the RSS before planning, and cost / optimum.

Parameter study (Sect. 4.4): on maps 1-3 (0.25 m), mgso in both variants, one parameter varied at a time
from the paper's setting (population 25, 40 iterations, rho 0.4, beta 0.5, r0 5, k2 1, k3 80): population,
iterations, the cost constants k2 (turns) and k3 (incompletion), the luciferin decay rho, the range constant
beta and the initial range r0. Changing k2 or k3 changes the cost, so each such mission has its own optimum.
Reported: median cost / optimum over seeds, success rate and median time. Runs are resumable through a
checkpoint (benchmarks/results/scale-params.jsonl).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from uavgso.bench import default_jobs, make_tasks, progress_bar, run_bench, warm_up
from uavgso.spec import CostSpec, GridSpec, MissionSpec
from uavgso.mission_file import load_mission

ROOT = Path(__file__).resolve().parents[1]
MISSIONS = ROOT / "missions"
GRID_CASES = [("map1", 0.5), ("map1", 0.25), ("map1", 0.1), ("large", 1.0)]
BASE = {"population": 25, "iterations": 40, "rho": 0.4, "beta": 0.5, "r0": 5.0, "k2": 1.0, "k3": 80.0}
STUDY: dict[str, list] = {
    "population": [10, 20, 25, 30, 50],
    "iterations": [10, 25, 40, 80],
    "k2": [0.0, 1.0, 5.0],
    "k3": [10.0, 80.0, 200.0],
    "rho": [0.1, 0.4, 0.7, 0.9],
    "beta": [0.1, 0.5, 1.0],
    "r0": [1.0, 5.0, 20.0],
}


def _rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # Linux: KiB


def case_spec(name: str, step: float) -> MissionSpec:
    if name == "large":
        from uavgso.scenarios import generate

        return generate("large", 0)
    spec = load_mission(MISSIONS / f"{name}.yaml")
    return spec.model_copy(update={"grid": GridSpec(step_m=step, max_memory_mb=8192)})


def run_case(name: str, step: float, planner: str, variant: str, seeds: int) -> dict:
    """One grid case in this process: build, warm up, solve; times and peak memory."""
    from uavgso.pipeline import solve
    from uavgso.problem import build_problem

    warm_up([planner])
    spec = case_spec(name, step)
    t0 = time.perf_counter()
    problem = build_problem(spec)
    build_s = time.perf_counter() - t0
    rss_before = _rss_mb()
    runs = [solve(spec, planner, s, problem, population=25, iterations=40, variant=variant)
            for s in (range(seeds) if planner != "optimal" else [0])]
    return {"mission": name, "step": step, "planner": planner, "variant": runs[0].variant,
            "points": problem.grid.n_points, "build_s": build_s,
            "solve_s": float(np.median([r.elapsed_s for r in runs])),
            "cost": float(np.median([r.cost.total for r in runs])),
            "reached": float(np.mean([r.reached for r in runs])),
            "rss_before_mb": rss_before, "peak_rss_mb": _rss_mb()}


def grid_study(seeds: int, cases=GRID_CASES) -> list[dict]:
    """Every grid case in its own subprocess, one after the other (so peaks and times do not mix)."""
    rows = []
    for name, step in cases:
        for planner, variant in (("optimal", "default"), ("mgso", "default"), ("mgso", "paper")):
            cmd = [sys.executable, __file__, "--case", name, str(step), planner, variant, str(seeds)]
            print(f"scale: {name} step {step} {planner} {variant}", file=sys.stderr, flush=True)
            out = subprocess.run(cmd, capture_output=True, text=True)
            if out.returncode != 0:
                print(out.stderr.strip().splitlines()[-1] if out.stderr.strip() else "failed", file=sys.stderr)
                continue
            rows.append(json.loads(out.stdout.strip().splitlines()[-1]))
    return rows


def grid_table(rows: list[dict]) -> str:
    opt = {(r["mission"], r["step"]): r["cost"] for r in rows if r["planner"] == "optimal"}
    lines = ["| mission | step (m) | grid points | planner | variant | build (s) | solve (s, median) "
             "| peak RSS before solving (MB) | peak RSS (MB) | cost / optimum (median) | success |",
             "|---|---:|---:|---|---|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        o = opt.get((r["mission"], r["step"]))
        ratio = f"{r['cost'] / o:.3f}" if o else "-"
        lines.append(f"| {r['mission']} | {r['step']} | {r['points']:,} | {r['planner']} | {r['variant']} | "
                     f"{r['build_s']:.3f} | {r['solve_s']:.3f} | {r['rss_before_mb']:.0f} | {r['peak_rss_mb']:.0f} | "
                     f"{ratio} | {100 * r['reached']:.0f} % |")
    return "\n".join(lines)


def _label(spec: MissionSpec, key: str, value: float) -> str:
    """The mission label of a cost-constant setting (the base mission at the paper's value)."""
    return spec.name if value == BASE[key] else f"{spec.name}[{key}={value:g}]"


def _with_cost(spec: MissionSpec, key: str, value: float) -> tuple[str, MissionSpec]:
    cost = CostSpec(**(spec.cost.model_dump() | {key: value}))
    return _label(spec, key, value), spec.model_copy(update={"cost": cost})


def param_tasks(seeds: int, maps=(1, 2, 3), study=STUDY) -> list:
    """Tasks of the parameter study; the paper's setting, shared by every row, runs once."""
    base = [load_mission(MISSIONS / f"map{m}.yaml") for m in maps]
    tasks = make_tasks([(s.name, s) for s in base], ("optimal",), seeds)
    for key, values in study.items():
        for v in values:
            budget = {"population": BASE["population"], "iterations": BASE["iterations"]}
            missions = [(s.name, s) for s in base]
            planners: tuple[str, ...] = ("mgso",)
            params = None
            if key in ("k2", "k3"):
                missions = [_with_cost(s, key, v) for s in base]
                planners = ("mgso", "optimal")
            elif key in budget:
                budget[key] = v
            elif v != BASE[key]:
                params = {key: v}
            tasks += make_tasks(missions, planners, seeds, ("default", "paper"), params=params, **budget)
    unique, seen = [], set()
    for t in tasks:
        if t.key not in seen:
            seen.add(t.key)
            unique.append(dataclasses.replace(t, index=len(unique)))
    return unique


def _matches(run: dict, key: str, value) -> bool:
    """Whether a run belongs to the study's row (key, value)."""
    params = run.get("params", {})
    budget = {"population": BASE["population"], "iterations": BASE["iterations"]}
    if key in budget:
        budget[key] = value
    if run["population"] != budget["population"] or run["iterations"] != budget["iterations"]:
        return False
    if key in ("rho", "beta", "r0"):
        return params == ({} if value == BASE[key] else {key: value})
    return not params


def param_cell(runs: list[dict], opt: dict[str, float], key: str, value, variant: str, m: int):
    """(median cost / optimum, success rate, median time) of mgso for one study setting, or None."""
    mission = f"map{m}" if key not in ("k2", "k3") or value == BASE[key] else f"map{m}[{key}={value:g}]"
    sel = [r for r in runs if r["planner"] == "mgso" and r["variant"] == variant
           and r["mission"] == mission and _matches(r, key, value)]
    if not sel or mission not in opt:
        return None
    return (float(np.median([r["cost"]["total"] for r in sel]) / opt[mission]),
            float(np.mean([r["reached"] for r in sel])), float(np.median([r["elapsed_s"] for r in sel])))


def _optima(runs: list[dict]) -> dict[str, float]:
    return {r["mission"]: r["cost"]["total"] for r in runs if r["planner"] == "optimal"}


def param_table(runs: list[dict], maps=(1, 2, 3), study=STUDY) -> str:
    opt = _optima(runs)
    head = "| parameter | value | variant | " + " | ".join(f"map{m}: cost / opt, success, time (s)" for m in maps) + " |"
    lines = [head, "|---|---:|---|" + "---:|" * len(maps)]
    for key, values in study.items():
        for v in values:
            for variant in ("default", "paper"):
                cells = []
                for m in maps:
                    c = param_cell(runs, opt, key, v, variant, m)
                    cells.append("-" if c is None else f"{c[0]:.3f}, {100 * c[1]:.0f} %, {c[2]:.3f}")
                mark = " (paper)" if v == BASE[key] else ""
                lines.append(f"| {key} | {v:g}{mark} | {variant} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def param_plot(runs: list[dict], path: Path, maps=(1, 2, 3), study=STUDY) -> None:
    """One panel per parameter: median cost / optimum against its value, per map and variant."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    opt = _optima(runs)
    cols = min(4, len(study))
    rows = -(-len(study) // cols)
    fig = Figure(figsize=(4.2 * cols, 3.4 * rows), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, cols, squeeze=False).ravel()
    for ax in axes[len(study):]:
        ax.set_visible(False)
    for ax, (key, values) in zip(axes, study.items()):
        for m, colour in zip(maps, ("tab:blue", "tab:orange", "tab:green")):
            for variant, style in (("paper", "-o"), ("default", "--s")):
                pts = [(v, param_cell(runs, opt, key, v, variant, m)) for v in values]
                pts = [(v, c[0]) for v, c in pts if c is not None]
                if pts:
                    ax.plot(*zip(*pts), style, color=colour, label=f"map{m} {variant}", markersize=4)
        ax.axvline(BASE[key], color="grey", lw=0.8, ls=":")
        ax.set_title(key)
        ax.set_xlabel(f"{key} (dotted: paper's value)")
        ax.set_ylabel("median cost / optimum")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="Time/memory against grid size, and the Sect. 4.4 parameter study.")
    ap.add_argument("--case", nargs=5, metavar=("MISSION", "STEP", "PLANNER", "VARIANT", "SEEDS"),
                    help=argparse.SUPPRESS)
    ap.add_argument("--seeds", type=int, default=5, help="seeds per setting (default 5)")
    ap.add_argument("--jobs", type=int, default=None, help="worker processes for the parameter study")
    ap.add_argument("--grid-only", action="store_true")
    ap.add_argument("--params-only", action="store_true")
    ap.add_argument("--quick", action="store_true", help="2 seeds, small cases and a reduced study")
    ap.add_argument("--markdown", type=Path, help="write the tables here (default: stdout)")
    ap.add_argument("--checkpoint", type=Path, default=ROOT / "benchmarks" / "results" / "scale-params.jsonl")
    ap.add_argument("--images", type=Path, default=ROOT / "docs" / "images",
                    help="where the parameter-study plot goes (default docs/images)")
    args = ap.parse_args(argv)
    if args.case:
        name, step, planner, variant, seeds = args.case
        print(json.dumps(run_case(name, float(step), planner, variant, int(seeds))))
        return 0
    seeds = 2 if args.quick else args.seeds
    md = ["# Scaling and parameter study", ""]
    if not args.params_only:
        cases = [("map1", 0.5), ("map1", 0.25)] if args.quick else GRID_CASES
        md += ["## Time and peak memory against grid size", "", grid_table(grid_study(seeds, cases)), ""]
    if not args.grid_only:
        study = {"population": [10, 25], "rho": [0.4, 0.9]} if args.quick else STUDY
        maps = (1,) if args.quick else (1, 2, 3)
        tasks = param_tasks(seeds, maps, study)
        ck = args.checkpoint.with_name(args.checkpoint.stem + "-quick.jsonl") if args.quick else args.checkpoint
        ck.parent.mkdir(parents=True, exist_ok=True)
        print(f"scale: parameter study, {len(tasks)} runs, checkpoint {ck}", file=sys.stderr)
        runs = run_bench(tasks, jobs=args.jobs or default_jobs(), checkpoint=ck,
                         progress=progress_bar(len(tasks), label="params", lines_every=max(1, len(tasks) // 20)))
        plot = args.images / "parameter-study.png"
        param_plot(runs, plot, maps, study)
        rel = os.path.relpath(plot, args.markdown.parent) if args.markdown else str(plot)
        md += ["## Effect of the parameters (Sect. 4.4), mGSO", "",
               f"Median over seeds 0..{seeds - 1}; cost relative to the exact optimum of the same cost; "
               "'(paper)' marks the paper's value.", "", param_table(runs, maps, study), "",
               f"![median cost / optimum against each parameter]({rel})", ""]
    text = "\n".join(md)
    if args.markdown:
        args.markdown.parent.mkdir(parents=True, exist_ok=True)
        args.markdown.write_text(text, encoding="utf-8")
    else:
        print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
