"""``uavgso plot``: draw a planned mission, or the planners' convergence, to a PNG, SVG or PDF file."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..errors import UsageError
from .plan import add_planner_options, planner_overrides

EPILOG = """\
examples:
  uavgso plot missions/map1.yaml -o map1.png
  uavgso plot missions/threats2d.yaml --seed 2 -o threats.svg
  uavgso plot missions/map2.yaml --history --planners mgso,mgso:paper,optimal --seeds 10 -o history.png
  uavgso plot missions/sites/berlin.yaml -o berlin.png

The plan figure shows a 3D view, the top/side/front projections, this run's best cost per iteration, and
speed, acceleration and clearance over time against the vehicle's limits and the safety margin (a mission
with a single flight level gets one large top view). A site gets a top view in metres with longitude and
latitude on the opposite axes (footprints by height, buildings above the ceiling outlined, no-fly zones
hatched, the planned route, the waypoints and the trajectory) and its height along the way under the band. --history plans the grid path only, with every
planner in --planners (NAME or NAME:VARIANT) for --seeds seeds counting up from --seed; planners that do
not iterate (optimal, dijkstra) are drawn as horizontal reference lines.
"""


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``plot`` sub-command."""
    p = sub.add_parser("plot", help="draw a planned mission (or planner convergence) to .png/.svg/.pdf",
                       description="Plan a mission and draw it: world, grid path, waypoints, trajectory and "
                                   "its speed/acceleration/clearance; or, with --history, best cost per "
                                   "iteration for several planners.",
                       epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("mission", metavar="MISSION", help="mission YAML file")
    add_planner_options(p)
    p.add_argument("-o", "--output", metavar="FILE", type=Path, required=True,
                   help="output image: FILE.png, FILE.svg or FILE.pdf")
    p.add_argument("--history", action="store_true",
                   help="plot best cost per iteration for --planners instead of the planned mission")
    p.add_argument("--planners", metavar="LIST",
                   help="with --history: comma-separated NAME[:VARIANT] (default: the planner, and optimal)")
    p.add_argument("--seeds", type=int, metavar="N",
                   help="with --history: seeds per planner, from --seed upwards (default 1); the median "
                        "and inter-quartile band are drawn when N > 1")
    p.set_defaults(func=run)


def _check_args(args: argparse.Namespace) -> None:
    if not args.history and (args.planners is not None or args.seeds is not None):
        raise UsageError("--planners and --seeds need --history")
    if args.history and args.seeds is not None and args.seeds < 1:
        raise UsageError(f"--seeds must be at least 1, got {args.seeds}")


def _history_entries(args: argparse.Namespace, default_planner: str) -> list[str]:
    if args.planners is not None:
        entries = [e.strip() for e in args.planners.split(",") if e.strip()]
        if not entries:
            raise UsageError("--planners: give at least one planner")
        return entries
    first = args.planner or default_planner
    return [first] + ([] if first == "optimal" else ["optimal"])


def run(args: argparse.Namespace) -> int:
    """Plan (or solve for every seed and planner), draw and save; returns the exit code."""
    _check_args(args)
    from .. import plot  # after argument checks: planning and matplotlib are the slow part

    output = plot.check_output(args.output)  # a bad extension fails before any planning
    import matplotlib

    matplotlib.use("Agg")  # this process only draws to files
    from ..mission_file import load_mission
    from ..pipeline import run_pipeline
    from ..problem import PlanningProblem

    spec = load_mission(args.mission)
    if args.history:
        base = spec.planner.seed if args.seed is None else args.seed
        seeds = list(range(base, base + (args.seeds or 1)))
        runs = plot.collect_histories(spec, _history_entries(args, spec.planner.algorithm), seeds,
                                      **planner_overrides(args))
        fig = plot.history_figure(spec, runs)
    else:
        out = run_pipeline(spec, args.planner, args.seed, **planner_overrides(args))
        if isinstance(out.problem, PlanningProblem):
            fig = plot.plan_figure(out)
        else:  # a site: its top view with longitude and latitude
            from ..sites.plot import site_figure

            fig = site_figure(out)
    plot.save_figure(fig, output)
    print(f"uavgso: wrote {output}", file=sys.stderr)
    return 0
