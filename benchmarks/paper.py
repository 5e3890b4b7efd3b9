"""The paper's experiments (Sect. 4, Tables 5-10) as one command; writes docs/benchmarks.md and its plots.

    bash benchmarks/run_all.sh                 # everything in docs/benchmarks.md (scale study, then this)
    python benchmarks/paper.py                 # 20 seeds; resumable (re-run the same command after a stop)
    python benchmarks/paper.py --seeds 5 --jobs 2
    python benchmarks/paper.py --quick         # 2 seeds, output under benchmarks/results/quick/ (smoke test)

Runs: maps 1-3 (``missions/map{1,2,3}.yaml``, metres at 0.25 m) and their paper profiles
(``missions/map{1,2,3}-paper-profile.yaml``: the authors' grid, inflation and node-count fuel, whose costs
are comparable with the paper's), each at the paper's two budgets (population 20 / 25 iterations, and
25 / 40; 30 / 40 on map 2), mGSO, PSO, IBA and BBO in the default and paper variants, seeds 0..N-1, plus
dijkstra and optimal once per mission; and the 2-D threat map (``missions/threats2d.yaml``, population 100,
100 iterations). Every finished run is appended to a checkpoint (JSON lines); a re-run skips those runs,
so an interrupted benchmark resumes where it stopped. Progress goes to stderr.

The Markdown puts our numbers beside the paper's (Tables 5-7: best cost and time per algorithm and budget;
Tables 8-10: best cost per iteration) with the account in ``ACCOUNT``.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import json
import os
import platform
import subprocess
import sys
from pathlib import Path

import numpy as np

from uavgso.bench import (Run, convergence_columns, convergence_table, default_jobs, load_missions,
                          make_tasks, progress_bar, report_iterations, run_bench, summarize, summary_table)
from uavgso.bench_plots import convergence_plots, plot_name
from uavgso.scenarios import SCENARIOS, generate

ROOT = Path(__file__).resolve().parents[1]
MISSIONS = ROOT / "missions"
METAHEURISTICS = ("mgso", "pso", "iba", "bbo")
REFERENCE = ("dijkstra", "optimal")
VARIANTS = ("default", "paper")
BUDGETS = {1: ((20, 25), (25, 40)), 2: ((20, 25), (30, 40)), 3: ((20, 25), (25, 40))}
THREATS_BUDGET = (100, 100)
SCENARIO_BUDGET = (25, 40)


def scenario_missions() -> list:
    """The generated scenarios beyond the paper (seed 0 of each), labelled by name."""
    return [(spec.name, spec) for spec in (generate(name, 0) for name in SCENARIOS)]

# Tables 5-7 of the paper: (algorithm, population, iterations, best cost in points, time in "units").
PAPER_TABLES_5_7: dict[int, list[tuple[str, int, int, float, float]]] = {
    1: [("dijkstra", 20, 25, 308.20, 127.03), ("mgso", 20, 25, 314.70, 8.71), ("pso", 20, 25, 311.00, 12.42),
        ("iba", 20, 25, 346.80, 11.75), ("bbo", 20, 25, 317.60, 8.70), ("dijkstra", 25, 40, 308.20, 131.75),
        ("mgso", 25, 40, 305.40, 15.93), ("pso", 25, 40, 322.80, 23.45), ("iba", 25, 40, 310.60, 22.31),
        ("bbo", 25, 40, 308.70, 15.29)],
    2: [("dijkstra", 20, 25, 256.60, 18.56), ("mgso", 20, 25, 293.90, 10.95), ("pso", 20, 25, 357.80, 28.37),
        ("iba", 20, 25, 370.90, 16.00), ("bbo", 20, 25, 363.10, 19.21), ("dijkstra", 30, 40, 256.60, 18.48),
        ("mgso", 30, 40, 337.90, 14.54), ("pso", 30, 40, 368.20, 36.42), ("iba", 30, 40, 364.30, 19.67),
        ("bbo", 30, 40, 333.10, 25.07)],
    3: [("dijkstra", 20, 25, 309.30, 123.79), ("mgso", 20, 25, 324.60, 10.56), ("pso", 20, 25, 320.40, 15.59),
        ("iba", 20, 25, 337.40, 13.50), ("bbo", 20, 25, 325.00, 10.09), ("dijkstra", 25, 40, 309.30, 123.23),
        ("mgso", 25, 40, 312.32, 18.70), ("pso", 25, 40, 368.20, 26.67), ("iba", 25, 40, 364.30, 25.35),
        ("bbo", 25, 40, 333.10, 18.76)],
}
# Tables 8-10: best cost at these iterations, columns GSO, PSO, BBO, IBA (the paper's order).
PAPER_TABLES_8_10: dict[int, dict[int, tuple[float, float, float, float]]] = {
    1: {1: (360.90, 371.10, 355.80, 455.80), 5: (330.40, 364.50, 337.20, 334.50),
        10: (326.40, 345.70, 337.20, 334.50), 15: (301.60, 330.80, 307.20, 334.50),
        20: (301.60, 330.80, 307.20, 334.50), 25: (301.60, 330.80, 307.20, 334.20),
        30: (301.60, 330.80, 307.20, 334.20), 35: (301.60, 330.80, 307.20, 331.20)},
    2: {1: (991.15, 762.68, 392.10, 1128.7), 5: (779.57, 472.50, 392.10, 702.59),
        10: (686.42, 361.10, 392.10, 442.60), 15: (667.66, 360.40, 362.80, 442.60),
        20: (667.66, 360.40, 362.80, 417.10), 25: (645.25, 360.40, 362.80, 368.40),
        30: (631.24, 360.40, 362.80, 368.40), 35: (319.90, 360.40, 362.80, 352.80),
        40: (319.90, 360.40, 362.80, 352.80), 45: (319.90, 360.40, 362.80, 352.80),
        50: (319.90, 353.80, 362.80, 352.80)},
    3: {1: (377.00, 411.40, 491.40, 505.70), 5: (367.40, 354.10, 382.60, 412.70),
        10: (367.40, 324.60, 325.00, 366.60), 15: (333.30, 324.60, 325.00, 345.30),
        20: (333.30, 324.40, 325.00, 343.60), 25: (328.10, 324.40, 325.00, 342.80),
        30: (328.10, 324.40, 325.00, 342.80), 35: (328.10, 324.40, 325.00, 342.80)},
}
PAPER_8_10_ORDER = ("mgso", "pso", "bbo", "iba")
# The account of the results, by section. It was written from the 20-seed run of 2026-12-13 (commit in the
# report header); a re-run with other seeds or code refreshes the tables and plots but not this text, so read
# the numbers it quotes against the tables.
ACCOUNT: dict[str, str] = {
    "summary": """\
**Headline.** With the straightening local search (the `default` variant), mGSO reaches the exact optimum of the
paper's cost in the median on all three maps, at both of the paper's budgets and on both grids: 271 / 241 / 277
points on the paper profile, 34 / 45 / 35 on the 0.25 m grid (the planner-core benchmark,
`benchmarks/bench_planner.py`, gives median/optimum 1.000 / 1.000 / 1.000 at population 25, 40 iterations, worst
1.000 / 1.011 / 1.000, 0.18-0.24 s a run). The baselines with the same local search do exactly as well: on maps
this small the local search, not the swarm's control logic, does the work, and all four default variants tie at
the optimum. "mGSO at least as good as the best of PSO/IBA/BBO in median on at least 2 of 3 maps" therefore holds,
as ties, on all three; mGSO is not better than them.

**As written** (the `paper` variant), mGSO is the *weakest* of the four metaheuristics on every map and budget: on
the 0.25 m grid at the larger budget its median is 2.0 (Map 1), 3.2 (Map 2, population 30; only 70 % of runs reach
the goal) and 3.1 (Map 3) times the optimum, against 1.7-2.1 times for IBA, the best of the baselines as written. This is the reverse of the paper's claim. Three reasons, each visible in the code:
(1) eq. 9 grows a range while it holds fewer than n_t = 5 neighbours, up to r_s = 50.2 m, far beyond the
distances between paths on these maps, so soon nearly every glowworm sees every brighter one and only the
brightest mutates (Case 2); the rest copy a better path and regrow its tail with Algorithm 2, whose random choice
among viable moves makes staircases with 40-90 turns; (2) without elitism a moved glowworm replaces a better old
one, so the swarm forgets its arrivals (on Map 2 Algorithm 2 alone almost never arrives: the walls force the path
to move against the goal direction in z); (3) the paper's Case 1 pulls toward a brighter neighbour but does not
keep the result only when it is better. The baselines keep a memory (personal/global best in PSO, loudness
acceptance in IBA, elites in BBO), and that is what separates them here.

**Against the paper's numbers** (paper profile, best of 20 seeds, as the paper's "best cost"): our PSO, IBA and BBO
as written land near the paper's values (Map 1, 25/40: 308 / 293 / 317 against 322.8 / 310.6 / 308.7), our mGSO as
written does not (339 against 305.4; Map 2: 334 against 337.9 at 30/40, the one map where they agree). The paper's
Dijkstra (308.2 / 256.6 / 309.3) is far above a length-only Dijkstra on this grid (273 / 242 / 279) and above the
exact optimum (271 / 241 / 277), so the paper's grid, inflation or counting must differ from the authors' early code
in ways the paper does not say; no tie-break reproduces it (`dijkstra` with `first`, `fewest_turns`, `random`:
1.007 / 1.000 / 1.18 times the optimum on Map 1). Every run of every planner here costs at least the exact optimum,
as it must; the paper's Table 5 claim that mGSO beats Dijkstra is possible only because its Dijkstra ignores turns.

**Times.** The paper's times are MATLAB in unnamed units; ours are seconds of compiled kernels. As written, mGSO is
5-30 times slower than the other algorithms as written, because eq. 7 needs the distance between every pair of
paths each iteration (the Hausdorff distance, O(n^2 L) per iteration; pairs of unchanged paths are reused, which
helps the elitist default variant most). With the local search all four take 0.1-0.5 s a run at these budgets.""",
    "map 1, paper profile": """\
All default variants find the optimum (271) in every run from the first iterations on. As written, mGSO's median
(395 at 25/40) is the highest of the four and 10 % of its runs stop short of the goal (the 80-per-metre penalty
shows in the worst values); the paper reports 305.4 for its best run, ours is 339.""",
    "map 2, paper profile": """\
Map 2 is the hard one for Algorithm 2: seven full-width walls alternate top and bottom, so every path must climb
and dive against the goal direction. As written, only 30 % (20/25) and 65 % (30/40) of mGSO's runs reach the goal;
the baselines reach it in 85-100 %. The paper's Table 9 shows the same shape for its mGSO (stuck above 600 until
iteration 35), but the paper then reports a final 319.9, which our as-written runs do not reach (median 439.5).""",
    "map 3, paper profile": """\
Map 3 adds six walls to Map 1. The default variants are again at the optimum (277) in every run. As written, mGSO's
median is 429 at 25/40 (paper: best 312.32), IBA's 343 (paper: 364.3).""",
    "map 1": """\
On the 0.25 m grid with fuel in metres, the exact optimum is 34.0 (29.0 m, 5 turns). Every default variant reaches it
in every run; `dijkstra` (length only, first-found tie-break) pays 37.0 for the same length with 8 turns.""",
    "map 2": """\
The optimum is 45.0 (33.0 m, 12 turns). At 20/25 mGSO's median is 45.25 (0.6 % above the optimum; BBO 1.1 %, PSO
and IBA at the optimum); at 30/40 all four default variants reach 45.0 in the median, worst 45.5-46.5.""",
    "map 3": """\
The optimum is 35.0. Every default variant reaches it in every run at both budgets; as written, the four
algorithms sit at 2.1-3.3 times the optimum, mGSO highest.""",
    "scenarios": """\
mGSO's default variant is within 10 % of the optimum in the median on every generated scenario: at the optimum on
the forest, urban, narrow-passage and bug-trap maps (all four metaheuristics are), and 1.8 % above it on the
200 m x 200 m x 50 m map (454 against 446; PSO 3.1 %, IBA 4.7 %, BBO 2.6 %), where it is the best of the four but
also the slowest (1.2 s a run against 0.4 s). Before the sliding walk was added to the default variants, mGSO
reached the goal of the large map in 1 run of 4 (median 8.7 times the optimum): Algorithm 2's random non-viable
steps do not get round obstacles tens of cells wide. The four smaller generators turned out easy for every
default variant; harder seeds or denser settings would separate them more.""",
    "scale": """\
**Scale.** The exact optimum takes 0.03 s at step 0.25 m and 0.39 s at 0.1 m on Map 1 (1.5 M grid points, 266 MB
peak for the whole process, about 60 MB of it the search), 1.7 s on the 2 M-point large map; mGSO's default variant
takes 0.18 s and 0.38 s on Map 1 and 1.1 s on the large map, with almost no memory beyond the grid. Its time grows
with path length (the local search is quadratic in turn points) more than with the number of grid points. As
written, mGSO's cost ratio worsens as the grid gets finer (1.6, 2.0 and 4.5 times the optimum at 0.5, 0.25 and
0.1 m) because Algorithm 2's staircases get more turns per metre, and it never reached the goal on the large map.

**Parameters (Sect. 4.4).** The default variant is at the optimum for every setting tried except 10 iterations
on Map 2 (2 % above): on these maps the local search makes it insensitive to population, iterations, rho, beta
and r0. As written, mGSO is sensitive to all of them, most on Map 2, where too few iterations (10: no run arrives;
25: 40 %), a small population (10: 20 % arrive), a slow range growth (beta 0.1) or a long luciferin memory (rho 0.1)
leave it about 9 times above the optimum; more budget helps only slowly (population 50: 3.1 times; 80 iterations:
3.6 times). The paper's remarks agree in direction: a very small population is worse, a large one mostly costs
time, a high k3 is needed for arrival (k3 = 10: 0-40 % arrive), and the turn weight k2 mostly changes how far the
as-written staircases are from the optimum (k2 = 0: 1.2-1.7 times; k2 = 5: 4.4-6.1 times).""",
    "threat map": """\
The paper gives only a picture for this experiment. Threat areas are soft here (10 per metre inside), so the optimum
(13.0: 10 m, 1 turn, 0.2 m inside a threat) trades a short path against a brush with a threat edge. All default
variants find it at once; as written, PSO reaches it in the median by iteration 55, BBO and IBA come close, and
mGSO ends at 19.1 in the median. `dijkstra` (fuel and threat, turns ignored) flies a 25.0 staircase.""",
}


def account(section: str) -> str:
    return ACCOUNT.get(section, "")


def experiment_tasks(seeds: int) -> list:
    """Every run of the experiment, in report order."""
    tasks = []
    for m, budgets in BUDGETS.items():
        for suffix in ("-paper-profile", ""):
            missions = load_missions([MISSIONS / f"map{m}{suffix}.yaml"])
            for k, (pop, its) in enumerate(budgets):
                planners = METAHEURISTICS + (REFERENCE if k == 0 else ())
                tasks += make_tasks(missions, planners, seeds, VARIANTS, pop, its)
    tasks += make_tasks(load_missions([MISSIONS / "threats2d.yaml"]), METAHEURISTICS + REFERENCE, seeds,
                        VARIANTS, *THREATS_BUDGET)
    tasks += make_tasks(scenario_missions(), METAHEURISTICS + REFERENCE, seeds, ("default",), *SCENARIO_BUDGET)
    return [dataclasses.replace(t, index=i) for i, t in enumerate(tasks)]


def _f(x: float | None, nd: int = 1) -> str:
    return "-" if x is None or not np.isfinite(x) else f"{x:.{nd}f}"


def _stats(runs: list[Run]) -> tuple[float, float, float, float, float]:
    c = np.array([r["cost"]["total"] for r in runs])
    return (float(c.min()), float(np.median(c)), float(c.max()),
            float(np.mean([r["reached"] for r in runs])), float(np.median([r["elapsed_s"] for r in runs])))


def _select(runs: list[Run], mission: str, planner: str, variant: str | None = None, pop: int | None = None,
            its: int | None = None) -> list[Run]:
    return [r for r in runs if r["mission"] == mission and r["planner"] == planner
            and (variant is None or r["variant"] == variant) and (pop is None or r["population"] == pop)
            and (its is None or r["iterations"] == its)]


def table_5_7(runs: list[Run], m: int) -> str:
    """The paper's Table 5/6/7 with our paper-profile numbers beside it."""
    mission = f"map{m}-paper-profile"
    opt = _select(runs, mission, "optimal")
    lines = [f"Exact optimum of the same cost on this grid (`optimal`): **{_f(opt[0]['cost']['total'])}**."
             if opt else "", "",
             "| algorithm | population | iterations | paper: best cost | paper: time (units) "
             "| ours, paper variant: best / median / worst | success | median time (s) "
             "| ours, default variant: best / median / worst | success | median time (s) |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for algo, pop, its, cost, time_units in PAPER_TABLES_5_7[m]:
        cells = []
        for variant in VARIANTS[::-1]:
            if algo in REFERENCE:
                rs = _select(runs, mission, algo)
            else:
                rs = _select(runs, mission, algo, variant, pop, its)
            if rs:
                b, med, w, ok, t = _stats(rs)
                cells.append(f"{_f(b)} / {_f(med)} / {_f(w)} | {100 * ok:.0f} % | {_f(t, 3)}")
            else:
                cells.append("- | - | -")
        if algo in REFERENCE:
            cells[1] = "(same) | | "
        lines.append(f"| {algo} | {pop} | {its} | {cost:.2f} | {time_units:.2f} | {cells[0]} | {cells[1]} |")
    return "\n".join(lines)


def table_8_10(runs: list[Run], m: int) -> str:
    """The paper's Table 8/9/10 beside our medians (paper profile, the larger budget, both variants)."""
    mission = f"map{m}-paper-profile"
    pop, its = BUDGETS[m][1]
    cols = convergence_columns(runs, mission, pop, its)
    paper = PAPER_TABLES_8_10[m]
    head = ["iteration"] + [f"paper {p}" for p in PAPER_8_10_ORDER]
    keys = [(p, v) for v in VARIANTS[::-1] for p in PAPER_8_10_ORDER if (p, v) in cols]
    head += [f"ours {p} ({v})" for p, v in keys]
    lines = ["| " + " | ".join(head) + " |", "|" + "---:|" * len(head)]
    for it in sorted(set(paper) | set(report_iterations(its))):
        row = [str(it)] + [f"{v:.2f}" for v in paper.get(it, ())] if it in paper else [str(it)] + ["-"] * 4
        row += [_f(float(cols[k][it - 1]), 2) if it <= len(cols[k]) else "-" for k in keys]
        lines.append("| " + " | ".join(row) + " |")
    return (f"Population {pop}, {its} iterations; ours: median over seeds of the best cost so far.\n\n"
            + "\n".join(lines))


def _images(runs: list[Run], mission: str, images: Path, rel: str) -> list[str]:
    out = []
    for pop, its in sorted({(r["population"], r["iterations"]) for r in runs
                            if r["mission"] == mission and r["population"] is not None}):
        for v in VARIANTS:
            name = plot_name(mission, pop, its, v)
            if (images / name).exists():
                out.append(f"![{mission}, population {pop}, {its} iterations, {v} variant]({rel}/{name})")
    return out


def _environment(seeds: int, jobs: int, scheduler: str | None) -> str:
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True,
                                text=True, timeout=10).stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        commit = "unknown"
    import numba
    import scipy

    where = f"Dask scheduler {scheduler}" if scheduler else f"{jobs} local worker process(es) on {os.cpu_count()} cores"
    return (f"Generated {datetime.date.today().isoformat()} by `bash benchmarks/run_all.sh` (`benchmarks/paper.py --seeds {seeds}`, then the scale study of `benchmarks/scale.py`) at commit "
            f"`{commit}`: Python {platform.python_version()}, numpy {np.__version__}, scipy {scipy.__version__}, "
            f"numba {numba.__version__}, {platform.machine()}; {where}. Times are each run's planner time "
            "(grid path only, compiled kernels loaded beforehand) and vary with the load of the machine.")


def write_report(runs: list[Run], out: Path, images: Path, seeds: int, jobs: int, scheduler: str | None) -> None:
    """docs/benchmarks.md: our numbers beside the paper's, plots, and marked places for the prose."""
    convergence_plots(runs, images)
    rel = os.path.relpath(images, out.parent)
    rows = summarize(runs)
    md = ["# Benchmarks: mGSO and its baselines on the paper's maps", "",
          f"> {_environment(seeds, jobs, scheduler)}", "",
          account("summary"), "",
          "## Setup", "",
          f"- Seeds 0..{seeds - 1} for every metaheuristic, budget and variant; `dijkstra` (length only, "
          "classic first-found tie-break) and `optimal` (exact turn-aware optimum of the same cost) once per mission.",
          "- mGSO, PSO, IBA and BBO share the representation, the cost, the initial paths (Algorithm 2), the path "
          "operators (Case 1 \"move toward\", Case 2 mutation) and the number of cost evaluations, "
          "n * (iterations + 1); only their control logic differs (see each planner's module docstring).",
          "- Variants: `paper` is each algorithm as written; `default` adds the shared straightening local search "
          "to every new path and sliding non-viable moves in Algorithm 2 (and, for mGSO, elitist acceptance); "
          "see `docs/algorithm.md`.",
          "- Missions `mapN-paper-profile` use the authors' grid (0.1 m in x, y; 0.5 m in z), obstacles inflated "
          "by 0.25 m and fuel counted in path nodes, so their costs compare with the paper's \"points\"; "
          "`mapN` use a 0.25 m grid and fuel in metres. Cost: fuel + 1 per turn + 80 * distance from the "
          "path's end to the goal.",
          "- The paper's times are MATLAB on a 3.4 GHz PC in unnamed units; compare ratios between algorithms, "
          "not values.",
          "- Note: the paper's Table 7 repeats Table 6's 30/40 values for PSO, IBA and BBO (368.20, 364.30, "
          "333.10) for Map 3; they are shown as printed.", ""]
    for m in BUDGETS:
        mission = f"map{m}-paper-profile"
        md += [f"## Map {m}, paper profile: Tables {4 + m} and {7 + m}", "", f"### Table {4 + m}", "",
               table_5_7(runs, m), "", f"### Table {7 + m}", "", table_8_10(runs, m), "",
               *_images(runs, mission, images, rel), "", account(f"map {m}, paper profile"), ""]
    for m in BUDGETS:
        mission = f"map{m}"
        md += [f"## Map {m}, 0.25 m grid, fuel in metres", "",
               summary_table([s for s in rows if s.mission == mission]), ""]
        for pop, its in BUDGETS[m]:
            md += [f"Median best cost per iteration, population {pop}, {its} iterations:", "",
                   convergence_table(runs, mission, pop, its), ""]
        md += [*_images(runs, mission, images, rel), "", account(f"map {m}"), ""]
    md += ["## 2-D threat map (Sect. 4.1, Table 4)", "",
           "The paper reports no numbers for it (Fig. 3 only). Threats are soft: 10 per metre flown inside.", "",
           summary_table([s for s in rows if s.mission == "threats2d"]), "",
           convergence_table(runs, "threats2d", *THREATS_BUDGET), "",
           *_images(runs, "threats2d", images, rel), "", account("threat map"), ""]
    md += ["## Generated scenarios (beyond the paper)", "",
           f"Seed 0 of each generator in `uavgso/scenarios.py` (`uavgso scenario NAME --seed 0`), default "
           f"variants, population {SCENARIO_BUDGET[0]}, {SCENARIO_BUDGET[1]} iterations.", ""]
    for label, spec in scenario_missions():
        md += [f"### {label}", "", summary_table([s for s in rows if s.mission == label]), "",
               *_images(runs, label, images, rel), ""]
    md += [account("scenarios"), ""]
    scale = out.parent / "scale.md"  # written by benchmarks/scale.py
    if scale.exists():
        md += [scale.read_text(encoding="utf-8").replace("# Scaling and parameter study", "## Scale and parameters", 1)
               .replace("\n## ", "\n### "), "", account("scale"), ""]
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(md), encoding="utf-8")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="Run the paper's experiments and write docs/benchmarks.md.")
    ap.add_argument("--seeds", type=int, default=20, help="seeds per metaheuristic, budget and variant (default 20)")
    ap.add_argument("--quick", action="store_true", help="2 seeds, output under benchmarks/results/quick/")
    ap.add_argument("--jobs", type=int, default=None, help="local worker processes (default: the usable cores)")
    ap.add_argument("--scheduler", help="Dask scheduler address (tcp://HOST:PORT) instead of local processes")
    ap.add_argument("--out", type=Path, help="Markdown file (default docs/benchmarks.md)")
    ap.add_argument("--images", type=Path, help="plot directory (default: images/ beside the Markdown file)")
    ap.add_argument("--checkpoint", type=Path, help="JSON-lines checkpoint (default benchmarks/results/paper-runs.jsonl)")
    ap.add_argument("--json", type=Path, help="also write all runs as one JSON list")
    args = ap.parse_args(argv)
    seeds = 2 if args.quick else args.seeds
    results = ROOT / "benchmarks" / "results"
    out = args.out or (results / "quick" / "benchmarks.md" if args.quick else ROOT / "docs" / "benchmarks.md")
    images = args.images or out.parent / "images"
    checkpoint = args.checkpoint or results / ("paper-runs-quick.jsonl" if args.quick else "paper-runs.jsonl")
    checkpoint.parent.mkdir(parents=True, exist_ok=True)
    jobs = args.jobs or default_jobs()
    tasks = experiment_tasks(seeds)
    print(f"paper benchmark: {len(tasks)} runs, checkpoint {checkpoint}", file=sys.stderr)
    runs = run_bench(tasks, jobs=jobs, scheduler=args.scheduler, checkpoint=checkpoint,
                     progress=progress_bar(len(tasks), label="paper", lines_every=max(1, len(tasks) // 50)))
    if args.json:
        args.json.write_text(json.dumps(runs) + "\n", encoding="utf-8")
    write_report(runs, out, images, seeds, jobs, args.scheduler)
    print(f"wrote {out} and plots in {images}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
