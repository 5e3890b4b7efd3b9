"""Sites at real scale (issue 11): time and peak memory against site size, and the flown length against the
straight line and against any-angle references.

Cases: the tests' sample site (``uavgso.sites.testing``: 260 m, a tower above the ceiling across the straight
line, no-fly zones, a ``.plan`` inclusion fence), the generated city (``uavgso.scenarios.city``, seed 0) at
250 m, 500 m, 1 km and 2 km (the 2 km one is ``uavgso scenario city``), and the shipped Berlin extract
(``missions/sites/berlin.yaml``). Each is written as
a mission file with its buildings in a GeoJSON file beside it (``benchmarks/results/sites/``), and measured in
fresh processes:

- ``plan``: in one process, after the imports, the stages of ``uavgso plan``: read the mission and its files,
  build the problem (with the memory guard's estimate), search (the coarse and fine levels), the flight path
  and the trajectory; the process's peak RSS (ru_maxrss) against the guard's estimate;
- ``cli``: the wall time of ``uavgso plan MISSION`` as a user runs it (interpreter start and imports included;
  the median of three runs);
- references, each shortened in the continuous map like the flight path: ``grid``, the same Lazy Theta* on
  one grid over the whole map at the finest step that fits ``--reference-points`` points, without the
  heuristic weight and without the fine level's tube; and OMPL's BIT* for ``--bit-seconds``, simplified,
  with the compiled exact segment test as its motion validator (bench extra).

``--cases boxes-200 boxes-500 boxes-1k``: maps like the issue's dense ones (200 m x 200 m x 50 m and 500 m x 500 m x
60 m at 0.5 m, 1 km x 1 km x 100 m at 1 m; 200 random boxes, seed 0), planned by ``anyangle``.

The straight line between start and goal is classed as ``free``, ``over`` (blocked only by buildings whose
inflated tops are below the ceiling: the target is 1.10 x its length) or ``around`` (blocked by a no-fly zone
or a tower above the ceiling: the target is 1.05 x the best reference).

    python benchmarks/bench_sites.py                          # every case, Markdown on stdout
    python benchmarks/bench_sites.py --cases city-250 berlin --bit-seconds 0
    python benchmarks/bench_sites.py --markdown docs/sites-table.md --json benchmarks/results/sites.json
"""

from __future__ import annotations

import argparse
import json
import math
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results" / "sites"
CITY_SIZES = {"city-250": 250.0, "city-500": 500.0, "city-1k": 1000.0, "city-2k": 2000.0}
CASES = ["sample", *CITY_SIZES, "berlin"]
#: maps like the issue's dense ones (L x L x H m at a step, 200 random boxes), planned by anyangle
BOXES = {"boxes-200": (200.0, 50.0, 0.5), "boxes-500": (500.0, 60.0, 0.5), "boxes-1k": (1000.0, 100.0, 1.0)}


def boxes_mission(case: str) -> dict:
    """200 boxes (seed 0), 1-6 % of the side wide, 20-120 % of the height tall (capped at it), start and goal
    near opposite corners; a margin of one grid step."""
    side, height, step = BOXES[case]
    rng = np.random.default_rng(0)
    obstacles = []
    for _ in range(200):
        c, size = rng.uniform(0.05 * side, 0.95 * side, 2), rng.uniform(0.01 * side, 0.06 * side, 2)
        top = min(float(rng.uniform(0.2 * height, 1.2 * height)), height)
        obstacles.append({"type": "box", "min": [float(c[0] - size[0] / 2), float(c[1] - size[1] / 2), 0.0],
                          "max": [float(c[0] + size[0] / 2), float(c[1] + size[1] / 2), top]})
    return {"name": case, "home": {"lat_deg": 47.4, "lon_deg": 8.5}, "bounds": {"min": [0, 0, 0],
            "max": [side, side, height]}, "grid": {"step_m": step}, "safety_margin_m": step, "obstacles": obstacles,
            "start": [0.02 * side, 0.02 * side, 0.1 * height], "goal": [0.98 * side, 0.98 * side, 0.2 * height],
            "planner": {"algorithm": "anyangle"}, "vehicle": {"cruise_speed_m_s": 10.0, "max_speed_m_s": 12.0,
                                                              "max_accel_m_s2": 3.0}}


def mission_file(case: str) -> Path:
    """The case's mission file (a generated city is written once, with its buildings beside it)."""
    if case == "berlin":
        return ROOT / "missions" / "sites" / "berlin.yaml"
    if case == "sample":
        from uavgso.sites.testing import write_sample_site

        return write_sample_site(OUT / "sample")
    from uavgso.scenarios import city
    from uavgso.sites.geojson import site_files
    from uavgso.mission_file import parse_mission

    path = OUT / f"{case}.yaml"
    if case in BOXES and not path.exists():
        from uavgso.spec import dump_mission

        OUT.mkdir(parents=True, exist_ok=True)
        path.write_text(dump_mission(parse_mission(boxes_mission(case), case)))
    if not path.exists():
        OUT.mkdir(parents=True, exist_ok=True)
        spec = parse_mission(city(np.random.default_rng(0), 0, size_m=CITY_SIZES[case]), case)
        spec = spec.model_copy(update={"name": case})
        text, (geojson, body) = site_files(spec, path)
        geojson.write_text(body)
        path.write_text(text)
    return path


def _peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # Linux: KiB


def straight_class(world, start: np.ndarray, goal: np.ndarray) -> str:
    """free, over (blocked only by buildings whose inflated tops are below the ceiling) or around."""
    if world.segments_free(start, goal)[0]:
        return "free"
    ceiling = float(world.bounds_hi[2])
    for solid in world.inflated:
        if solid.segments_hit(start[None, :], goal[None, :])[0]:
            if getattr(solid, "kind", "") != "building" or solid.hi[2] >= ceiling:
                return "around"
    return "over"


def run_plan(case: str) -> dict:
    """One case's stages in this process (after the imports)."""
    from uavgso.pipeline import problem_for, solve
    from uavgso.shorten import polyline_length
    from uavgso.sites.planner import site_flight_path, trajectory_resolution
    from uavgso.spec import PrismSpec
    from uavgso.mission_file import load_mission
    from uavgso.trajectory import plan_trajectory

    times = {}
    t = time.perf_counter()
    spec = load_mission(mission_file(case))
    times["load_s"] = time.perf_counter() - t
    t = time.perf_counter()
    problem = problem_for(spec)
    times["problem_s"] = time.perf_counter() - t
    t = time.perf_counter()
    result = solve(spec, None, None, problem)
    times["search_s"] = time.perf_counter() - t
    t = time.perf_counter()
    flight = site_flight_path(problem, result, spec.flight.path)
    times["flight_path_s"] = time.perf_counter() - t
    t = time.perf_counter()
    traj = plan_trajectory(flight.points, problem.world, spec.vehicle, mode=spec.flight.trajectory,
                           **trajectory_resolution(flight.length_m))
    times["trajectory_s"] = time.perf_counter() - t
    rep = traj.report
    start, goal = problem.start, problem.goal
    size = problem.hi - problem.lo
    return {"case": case, "size_m": [round(float(v)) for v in size],
            "buildings": sum(isinstance(ob, PrismSpec) for ob in spec.obstacles),
            "no_fly": sum(ob.type == "no_fly" for ob in spec.obstacles),
            "straight_m": float(np.linalg.norm(goal - start)),
            "straight": straight_class(problem.world, start, goal),
            **times, "plan_s": sum(times.values()), "peak_mb": _peak_mb(), "estimate_mb": problem.memory_mb,
            "levels": result.params["levels"], "route_m": polyline_length(result.path), "flown_m": flight.length_m,
            "duration_s": rep.duration_s, "within_limits": rep.within_limits, "min_clearance_m": rep.min_clearance_m,
            "margin_m": problem.world.margin, "free": bool(problem.world.path_free(flight.points)),
            "in_band": bool(np.all((flight.points[:, 2] >= problem.lo[2] - 1e-9) &
                                   (flight.points[:, 2] <= problem.hi[2] + 1e-9)))}


def run_reference(case: str, kind: str, points: int, seconds: float) -> dict:
    """A reference route's length, shortened in the continuous map (module docstring)."""
    from uavgso.collide import Obstacles
    from uavgso.pipeline import problem_for
    from uavgso.shorten import polyline_length, shorten
    from uavgso.sites.search import coarse_factor, coarse_grid, search_level
    from uavgso.mission_file import load_mission

    spec = load_mission(mission_file(case))
    problem = problem_for(spec)
    world = problem.search_world
    t = time.perf_counter()
    if kind == "grid":
        from uavgso.grid import axis_counts

        k = coarse_factor(np.array(axis_counts(problem.lo, problem.hi, problem.step)), points)
        grid = coarse_grid(problem.lo, problem.hi, problem.step, k)
        level = search_level(grid, problem.start, problem.goal, Obstacles.from_world(world), 1.0)
        route, step = level.route, k * float(problem.step[0])
        extra = {"step_m": step, "points": grid.n_points, "expanded": level.expanded}
    else:
        sys.path.insert(0, str(ROOT / "benchmarks"))
        from bench_flight import bitstar_route

        route, extra = bitstar_route(world, problem.start, problem.goal, seconds, 0), {"seconds": seconds}
    if route is None:
        return {"case": case, "kind": kind, "length_m": None, **extra}
    short = shorten(route, world)
    return {"case": case, "kind": kind, "length_m": polyline_length(short), "raw_m": polyline_length(route),
            "elapsed_s": time.perf_counter() - t, "peak_mb": _peak_mb(), **extra}


def _child(*args: str, timeout: float = 1800.0) -> dict:
    out = subprocess.run([sys.executable, __file__, *args], capture_output=True, text=True, timeout=timeout,
                         cwd=ROOT)
    if out.returncode != 0:
        raise RuntimeError(f"{' '.join(args)}: {out.stderr.strip()[-500:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def cli_wall(case: str, runs: int = 3) -> float:
    """The median wall time of ``uavgso plan`` on the case, over ``runs`` runs."""
    times = []
    for _ in range(runs):
        t = time.perf_counter()
        subprocess.run([sys.executable, "-m", "uavgso", "plan", str(mission_file(case))], check=True,
                       capture_output=True, cwd=ROOT)
        times.append(time.perf_counter() - t)
    return float(np.median(times))


def measure(case: str, points: int, seconds: float) -> dict:
    mission_file(case)
    _child("--plan", case)  # warm: the compiled kernels' cache
    row = _child("--plan", case)
    row["cli_s"] = cli_wall(case)
    refs = [_child("--reference", case, "grid", "--reference-points", str(points))]
    if seconds > 0:
        refs.append(_child("--reference", case, "bitstar", "--bit-seconds", str(seconds)))
    row["references"] = refs
    best = min((r["length_m"] for r in refs if r["length_m"] is not None), default=math.nan)
    row["best_reference_m"] = best
    row["vs_straight"] = row["flown_m"] / row["straight_m"]
    row["vs_reference"] = row["flown_m"] / best
    return row


def markdown(rows: list[dict]) -> str:
    def f(x, fmt=".2f"):
        return "n/a" if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, fmt)

    out = ["| case | size (m) | buildings / no-fly | straight line | search grid (coarse / fine) | plan (s): "
           "load, problem, search, flight path, trajectory = total | `uavgso plan` wall (s, median of 3) | peak RSS (MB) | "
           "guard estimate (MB) | estimate / peak |",
           "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        levels = " / ".join(f"{lv['step_m']:g} m: {lv['points'] / 1e6:.2f} M pts, {lv['expanded']:,} exp."
                            for lv in r["levels"]) or "straight"
        stages = ", ".join(f(r[k]) for k in ("load_s", "problem_s", "search_s", "flight_path_s", "trajectory_s"))
        out.append(f"| {r['case']} | {r['size_m'][0]} x {r['size_m'][1]} x {r['size_m'][2]} | {r['buildings']} / "
                   f"{r['no_fly']} | {r['straight']}, {r['straight_m']:.0f} m | {levels} | {stages} = "
                   f"**{f(r['plan_s'])}** | {f(r['cli_s'])} | {r['peak_mb']:.0f} | {r['estimate_mb']:.0f} | "
                   f"{r['estimate_mb'] / r['peak_mb']:.2f} |")
    out += ["", "| case | straight (m) | flown (m) | flown / straight | grid reference (m) | BIT* reference (m) | "
            "flown / best reference | target | met | trajectory (s) | within limits | min clearance (m) | "
            "legs free, in band |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        refs = {ref["kind"]: ref for ref in r["references"]}
        grid, bit = refs.get("grid", {}), refs.get("bitstar", {})
        grid_s = f"{f(grid.get('length_m'))} ({grid.get('step_m', 0):g} m grid)" if grid else "n/a"
        if r["straight"] in ("free", "over"):
            target, met = "<= 1.10 x straight", r["vs_straight"] <= 1.10
        else:
            target, met = "<= 1.05 x reference", r["vs_reference"] <= 1.05
        out.append(f"| {r['case']} | {r['straight_m']:.1f} | {r['flown_m']:.1f} | {r['vs_straight']:.4f} | {grid_s} | "
                   f"{f(bit.get('length_m'))} | {f(r['vs_reference'], '.4f')} | {target} | {'yes' if met else 'NO'} | "
                   f"{r['duration_s']:.1f} | {'yes' if r['within_limits'] else 'NO'} | {r['min_clearance_m']:.2f} "
                   f"(margin {r['margin_m']:g}) | {'yes' if r['free'] and r['in_band'] else 'NO'} |")
    return "\n".join(out)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--cases", nargs="+", default=CASES, choices=[*CASES, *BOXES],
                   help="cases (default: the sites; boxes-200, boxes-500, boxes-1k: maps like the issue's dense ones)")
    p.add_argument("--reference-points", type=int, default=20_000_000,
                   help="grid points of the grid reference (default 20 M: about 0.8 GB)")
    p.add_argument("--bit-seconds", type=float, default=20.0, help="BIT*'s time (0: no BIT* reference)")
    p.add_argument("--markdown", type=Path)
    p.add_argument("--json", type=Path)
    p.add_argument("--plan", help=argparse.SUPPRESS)
    p.add_argument("--reference", nargs=2, metavar=("CASE", "KIND"), help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.plan:
        print(json.dumps(run_plan(args.plan)))
        return
    if args.reference:
        print(json.dumps(run_reference(*args.reference, args.reference_points, args.bit_seconds)))
        return
    rows = []
    for case in args.cases:
        rows.append(measure(case, args.reference_points, args.bit_seconds))
        print(f"{case}: {rows[-1]['plan_s']:.2f} s, {rows[-1]['peak_mb']:.0f} MB, flown {rows[-1]['flown_m']:.1f} m",
              file=sys.stderr)
    text = markdown(rows)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(rows, indent=1) + "\n")
    if args.markdown:
        args.markdown.write_text(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
