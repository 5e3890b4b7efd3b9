"""``uavgso bench``: run planners x missions x seeds and write JSON, Markdown tables and plots;
``uavgso scenario``: write a generated mission file."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ..bench import (DEFAULT_PLANNERS, default_jobs, progress_bar, load_missions, make_tasks, markdown_report,
                     run_bench)
from ..errors import UsageError
from ..scenarios import SCENARIOS, SITES
from . import argtypes


def _names(text: str) -> list[str]:
    return [t.strip() for t in text.split(",") if t.strip()]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bench", help="benchmark planners on missions over seeds (Tables 5-10 style)",
                       description="Run every planner x mission x seed (seeds 0..N-1; deterministic planners once "
                                   "per mission) in parallel, and write the runs as JSON, Markdown tables and "
                                   "convergence plots. Results do not depend on --jobs.",
                       epilog="example: uavgso bench missions/map1.yaml missions/map2.yaml --seeds 20 "
                              "--population 25 --iterations 40 --markdown bench.md --plot plots/")
    p.add_argument("missions", nargs="+", metavar="MISSION", help="mission YAML files")
    p.add_argument("--planners", default=",".join(DEFAULT_PLANNERS),
                   help=f"comma-separated planners (default: {','.join(DEFAULT_PLANNERS)})")
    p.add_argument("--population", type=argtypes.count, help="swarm size (default: each mission's)")
    p.add_argument("--iterations", type=argtypes.non_negative_int, help="iterations (default: each mission's)")
    p.add_argument("--seeds", type=argtypes.count, default=10, help="seeds 0..N-1 per stochastic planner (default 10)")
    p.add_argument("--variant", default="default",
                   help="metaheuristic variant: default, paper, or both (also 'default,paper'); default: default")
    p.add_argument("--jobs", type=argtypes.count, default=None, help="local worker processes (default: the usable cores)")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="run on this Dask scheduler instead")
    p.add_argument("--json", metavar="FILE", help="write the runs as a JSON list ('-' for stdout)")
    p.add_argument("--markdown", metavar="FILE", help="write the tables as Markdown ('-' for stdout)")
    p.add_argument("--plot", metavar="DIR", help="write convergence plots (PNG) into this directory")
    p.add_argument("--checkpoint", metavar="FILE",
                   help="append finished runs to this JSON-lines file and skip runs already in it (resume)")
    p.set_defaults(func=run_bench_command)

    s = sub.add_parser("scenario", help="write a generated mission (forest, urban, narrow, bugtrap, large, city)",
                       description="Generate a scenario mission, deterministic from its seed, with start and goal "
                                   "free and connected. city is a 2 km site (1,000 buildings, two no-fly zones) for "
                                   "the site planner; with -o its buildings go to FILE-buildings.geojson beside it.",
                       epilog="examples:\n  uavgso scenario forest --seed 3 -o forest3.yaml\n"
                              "  uavgso scenario city -o city.yaml && uavgso plan city.yaml",
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    s.add_argument("name", choices=[*SCENARIOS, *SITES], help="scenario")
    s.add_argument("--seed", type=argtypes.seed, default=0, help="seed (default 0)")
    s.add_argument("-o", "--output", metavar="FILE", help="mission file to write (default: stdout)")
    s.set_defaults(func=run_scenario_command)


def _write(target: str, text: str) -> None:
    if target == "-":
        sys.stdout.write(text)
        return
    path = Path(target)
    if path.parent != Path("."):
        path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, encoding="utf-8")


def run_bench_command(args: argparse.Namespace) -> int:
    jobs = default_jobs() if args.jobs is None else args.jobs
    if jobs < 1:
        raise UsageError("--jobs must be >= 1")
    variants = ["default", "paper"] if args.variant == "both" else _names(args.variant)
    missions = load_missions(args.missions)
    from ..problem import build_problem

    for _, spec in missions:  # fail early (exit 6) on a query the map makes impossible
        build_problem(spec)
    tasks = make_tasks(missions, _names(args.planners), args.seeds, variants, args.population, args.iterations)
    runs = run_bench(tasks, jobs=jobs, scheduler=args.scheduler, checkpoint=args.checkpoint,
                     progress=progress_bar(len(tasks)))
    report = markdown_report(runs)
    if args.json:
        _write(args.json, json.dumps(runs, indent=1) + "\n")
    if args.markdown:
        _write(args.markdown, report + "\n")
    if args.plot:
        from ..bench_plots import convergence_plots

        convergence_plots(runs, args.plot)
    if not args.json and not args.markdown:
        print(report)
    return 0


def run_scenario_command(args: argparse.Namespace) -> int:
    from ..scenarios import generate
    from ..spec import dump_mission

    spec = generate(args.name, args.seed)
    if args.output and spec.is_site:  # a site's buildings go to a GeoJSON file beside it (fast to read)
        from ..sites.geojson import site_files

        mission, buildings = site_files(spec, Path(args.output))
        _write(str(buildings[0]), buildings[1])
        _write(args.output, mission)
        return 0
    text = dump_mission(spec)
    if args.output:
        _write(args.output, text)
    else:
        sys.stdout.write(text)
    return 0
