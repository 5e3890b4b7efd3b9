"""Benchmark runner, aggregation and tables: every planner x mission x seed, like the paper's Sect. 4.

A run is one ``pipeline.solve`` (the grid path only). Stochastic planners (those with a ``population``
parameter: the metaheuristics) run once per seed 0..N-1 and requested variant; deterministic ones
(``dijkstra``, ``optimal``) once per mission, with seed, population and iterations reported as null.
Runs go to local processes (``concurrent.futures``), or to a Dask cluster; each run draws from its own
``default_rng(seed)``, and results are put in a fixed order (mission, planner, variant, seed as requested),
so they are identical whatever the parallelism, except for the measured ``elapsed_s``.

A checkpoint file (JSON lines, one run a line, appended as runs finish) makes long benchmarks resumable:
runs already in it are not run again.

Tables: per mission and budget, the paper's Tables 5-7 (best / median / worst cost, median time, success
rate, median gap to ``optimal``) and Tables 8-10 (median best cost at iterations 1, 5, 10, ...).
"""

from __future__ import annotations

import concurrent.futures as cf
import hashlib
import json
import math
import multiprocessing
import os
import sys
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, TextIO

import numpy as np
from tqdm import tqdm

from .errors import UsageError
from .planners.base import PLANNERS, planner_specs
from .spec import MissionSpec
from .mission_file import load_mission

DEFAULT_PLANNERS = ("mgso", "pso", "iba", "bbo", "dijkstra", "optimal")
METAHEURISTICS = ("mgso", "pso", "iba", "bbo")
Run = dict[str, Any]


def is_stochastic(planner: str) -> bool:
    """Whether the planner's search draws from the rng (a metaheuristic, run once per seed)."""
    return planner_specs(planner).stochastic


@dataclass(frozen=True)
class Task:
    """One run: a planner on a mission with a seed (None for deterministic planners)."""

    index: int  # position in the output order
    mission: str  # label in the results (the mission's name, made unique)
    spec: MissionSpec
    planner: str
    variant: str | None
    seed: int | None
    population: int | None
    iterations: int | None
    params: tuple[tuple[str, Any], ...] = ()  # further planner parameters (e.g. a parameter study)

    @property
    def key(self) -> str:
        """Identity for checkpoints: the mission's content, planner, variant, seed, budget and parameters."""
        digest = hashlib.sha1(self.spec.model_dump_json().encode()).hexdigest()[:12]
        extra = ",".join(f"{k}={v!r}" for k, v in self.params)
        return (f"{self.mission}|{digest}|{self.planner}|{self.variant}|{self.seed}|{self.population}|"
                f"{self.iterations}|{extra}")


def load_missions(paths: Sequence[str | Path]) -> list[tuple[str, MissionSpec]]:
    """Load mission files (MissionFileError on the first bad one); labels are the names, made unique."""
    out: list[tuple[str, MissionSpec]] = []
    seen: dict[str, int] = {}
    for p in paths:
        spec = load_mission(p)
        seen[spec.name] = seen.get(spec.name, 0) + 1
        out.append((spec.name if seen[spec.name] == 1 else f"{spec.name}#{seen[spec.name]}", spec))
    return out


def make_tasks(missions: Sequence[tuple[str, MissionSpec]], planners: Sequence[str], seeds: int,
               variants: Sequence[str] = ("default",), population: int | None = None,
               iterations: int | None = None, params: dict[str, Any] | None = None) -> list[Task]:
    """Every run of the benchmark, in output order; ``params`` go to the stochastic planners that take them."""
    unknown = [p for p in planners if p not in PLANNERS]
    if unknown:
        raise UsageError(f"unknown planner {unknown[0]!r} (known: {', '.join(sorted(PLANNERS))})")
    bad = [v for v in variants if v not in ("default", "paper")]
    if bad:
        raise UsageError(f"unknown variant {bad[0]!r} (known: default, paper)")
    if seeds < 1:
        raise UsageError("--seeds must be >= 1")
    extra = tuple(sorted((params or {}).items()))
    tasks: list[Task] = []
    for label, spec in missions:
        pop = population if population is not None else spec.planner.population
        its = iterations if iterations is not None else spec.planner.iterations
        for planner in planners:
            if is_stochastic(planner):
                for v in variants:
                    for seed in range(seeds):
                        tasks.append(Task(len(tasks), label, spec, planner, v, seed, pop, its, extra))
            else:
                tasks.append(Task(len(tasks), label, spec, planner, None, None, None, None))
    return tasks


def run_task(task: Task) -> Run:
    """Run one task (in a worker) and return its JSON record."""
    from .pipeline import solve
    from .problem import build_problem

    problem = build_problem(task.spec)
    overrides = {"population": task.population, "iterations": task.iterations, "variant": task.variant,
                 **dict(task.params)}
    r = solve(task.spec, task.planner, task.seed, problem, **overrides)
    run = {
        "mission": task.mission, "planner": r.planner, "variant": r.variant, "seed": task.seed,
        "population": task.population, "iterations": task.iterations, "status": r.status.value,
        "cost": r.cost.as_dict(), "reached": r.reached, "evaluations": r.evaluations,
        "elapsed_s": r.elapsed_s, "history": list(r.history),
    }
    if task.params:
        run["params"] = dict(task.params)
    return run


class ProgressBar(Protocol):
    def update(self, n: int = 1) -> Any: ...

    def close(self) -> None: ...


class _LogLines:
    """One plain line every ``every`` runs and at the last, for a log that goes to a file (no bar)."""

    def __init__(self, total: int, stream: TextIO, label: str, every: int) -> None:
        self.total, self.stream, self.label, self.every, self.n = total, stream, label, every, 0

    def update(self, n: int = 1) -> None:
        before, self.n = self.n, self.n + n
        if self.n // self.every > before // self.every or (self.n == self.total and n > 0):
            self.stream.write(f"{self.label}: {self.n}/{self.total} runs\n")
            self.stream.flush()

    def close(self) -> None:
        pass

    def __enter__(self) -> "_LogLines":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def progress_bar(total: int, stream: TextIO | None = None, label: str = "bench",
                 lines_every: int = 0) -> ProgressBar:
    """A progress bar of ``total`` runs on ``stream`` (stderr), drawn only when it is a terminal; elsewhere
    silent, or, with ``lines_every`` > 0, one plain line every that many runs (for long jobs whose log goes
    to a file)."""
    stream = stream if stream is not None else sys.stderr
    if lines_every > 0 and not getattr(stream, "isatty", lambda: False)():
        return _LogLines(total, stream, label, lines_every)
    return tqdm(total=total, desc=label, unit="run", file=stream, disable=None, dynamic_ncols=True)


def _read_checkpoint(path: Path) -> dict[str, Run]:
    done: dict[str, Run] = {}
    if path.exists():
        for line in path.read_text(encoding="utf-8").splitlines():
            if line.strip():
                try:
                    rec = json.loads(line)
                except json.JSONDecodeError:
                    continue  # a line cut short by an interrupted run
                done[rec.pop("key")] = rec
    return done


def warm_up(planners: Sequence[str] = DEFAULT_PLANNERS) -> None:
    """Run each planner once on a tiny map, so that loading the compiled kernels (numba's on-disk cache)
    is not charged to whichever benchmark run a process happens to do first."""
    from .pipeline import solve
    from .mission_file import parse_mission

    spec = parse_mission({
        "name": "warm-up", "home": {"lat_deg": 47.0, "lon_deg": 8.0}, "grid": {"step_m": 1.0},
        "bounds": {"min": [0, 0, 0], "max": [4, 4, 2]}, "start": [0, 0, 0], "goal": [4, 4, 2],
        "obstacles": [{"type": "box", "min": [2, 0, 0], "max": [2, 3, 2]}]})
    for planner in dict.fromkeys(planners):
        for variant in ("default", "paper"):
            solve(spec, planner, 0, population=3, iterations=2, variant=variant)


def default_jobs() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:
        return max(1, os.cpu_count() or 1)


def _planners_of(todo: list[Task]) -> tuple[str, ...]:
    return tuple(dict.fromkeys(t.planner for t in todo))


def _local_results(todo: list[Task], jobs: int) -> Iterable[tuple[Task, Run]]:
    if not todo:
        return
    if jobs <= 1 or len(todo) <= 1:
        warm_up(_planners_of(todo))
        for t in todo:
            yield t, run_task(t)
        return
    ctx = multiprocessing.get_context("forkserver")
    with cf.ProcessPoolExecutor(max_workers=min(jobs, len(todo)), mp_context=ctx, initializer=warm_up,
                                initargs=(_planners_of(todo),)) as pool:
        futures = {pool.submit(run_task, t): t for t in todo}
        for f in cf.as_completed(futures):
            yield futures[f], f.result()


def _dask_results(todo: list[Task], scheduler: str) -> Iterable[tuple[Task, Run]]:
    try:
        from dask.distributed import Client, as_completed
    except ImportError:
        raise UsageError("--scheduler needs dask.distributed (pip install 'uavgso[dask]')") from None
    try:
        client = Client(scheduler, timeout=30)
    except OSError as exc:
        raise UsageError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
    try:
        if todo:
            client.run(warm_up, _planners_of(todo))
        futures = {client.submit(run_task, t, pure=False): t for t in todo}
        for f in as_completed(list(futures)):
            yield futures[f], f.result()
    finally:
        client.close()


def run_bench(tasks: Sequence[Task], *, jobs: int = 1, scheduler: str | None = None,
              checkpoint: str | Path | None = None, progress: ProgressBar | None = None,
              on_run: Callable[[Run], None] | None = None) -> list[Run]:
    """Run the tasks (locally over ``jobs`` processes, or on the Dask ``scheduler``); results in task order."""
    results: dict[int, Run] = {}
    todo = list(tasks)
    ck = Path(checkpoint) if checkpoint else None
    if ck is not None:
        done = _read_checkpoint(ck)
        todo = []
        for t in tasks:
            if t.key in done:
                results[t.index] = done[t.key]
            else:
                todo.append(t)
    bar = progress_bar(len(tasks)) if progress is None else progress  # closed when the runs are done
    if len(todo) < len(tasks):
        bar.update(len(tasks) - len(todo))
    stream = ck.open("a", encoding="utf-8") if ck is not None else None
    try:
        source = _dask_results(todo, scheduler) if scheduler else _local_results(todo, jobs)
        for task, run in source:
            results[task.index] = run
            if stream is not None:
                stream.write(json.dumps({"key": task.key} | run) + "\n")
                stream.flush()
            if on_run is not None:
                on_run(run)
            bar.update()
    finally:
        if stream is not None:
            stream.close()
        bar.close()
    return [results[t.index] for t in tasks]


# ---------------------------------------------------------------- aggregation


@dataclass(frozen=True)
class Summary:
    """One row of a Tables 5-7 style table."""

    mission: str
    planner: str
    variant: str
    population: int | None
    iterations: int | None
    runs: int
    best: float
    median: float
    worst: float
    median_time_s: float
    success_rate: float
    median_gap: float | None  # relative to optimal's cost on the mission, e.g. 0.05 for 5 %


def optimum_by_mission(runs: Iterable[Run]) -> dict[str, float]:
    """The ``optimal`` planner's cost per mission, where it ran."""
    return {r["mission"]: r["cost"]["total"] for r in runs if r["planner"] == "optimal"}


def group_runs(runs: Iterable[Run]) -> dict[tuple, list[Run]]:
    """Runs grouped by (mission, planner, variant, population, iterations), in first-seen order."""
    groups: dict[tuple, list[Run]] = {}
    for r in runs:
        groups.setdefault((r["mission"], r["planner"], r["variant"], r["population"], r["iterations"]), []).append(r)
    return groups


def summarize(runs: Sequence[Run]) -> list[Summary]:
    """Tables 5-7 rows, one per (mission, planner, variant, budget)."""
    opt = optimum_by_mission(runs)
    rows = []
    for (mission, planner, variant, pop, its), rs in group_runs(runs).items():
        cost = np.array([r["cost"]["total"] for r in rs])
        gap = None
        if mission in opt and opt[mission] > 0:
            gap = float(np.median(cost / opt[mission] - 1.0))
        rows.append(Summary(mission, planner, variant, pop, its, len(rs), float(cost.min()),
                            float(np.median(cost)), float(cost.max()),
                            float(np.median([r["elapsed_s"] for r in rs])),
                            float(np.mean([r["reached"] for r in rs])), gap))
    return rows


def report_iterations(iterations: int) -> list[int]:
    """Iterations reported in Tables 8-10 style tables: 1, 5, 10, 15, ... and the last."""
    its = [1] + list(range(5, iterations + 1, 5))
    if iterations >= 1 and its[-1] != iterations:
        its.append(iterations)
    return [i for i in its if i <= iterations]


def history_matrix(runs: Sequence[Run]) -> np.ndarray:
    """Best cost per iteration, one row per run (rows padded with their last value)."""
    n = max((len(r["history"]) for r in runs), default=0)
    out = np.full((len(runs), n), np.nan)
    for k, r in enumerate(runs):
        h = r["history"]
        if h:
            out[k, : len(h)] = h
            out[k, len(h):] = h[-1]
    return out


def budgets(runs: Sequence[Run]) -> list[tuple[str, int, int]]:
    """The (mission, population, iterations) settings of the stochastic runs, in first-seen order."""
    seen: dict[tuple[str, int, int], None] = {}
    for r in runs:
        if r["population"] is not None:
            seen[(r["mission"], r["population"], r["iterations"])] = None
    return list(seen)


# ---------------------------------------------------------------- tables


def _fmt(x: float | None, nd: int = 2) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    return f"{x:.{nd}f}"


def summary_table(rows: Sequence[Summary]) -> str:
    """A Markdown table like the paper's Tables 5-7."""
    lines = ["| planner | variant | population | iterations | runs | best | median | worst | median time (s) "
             "| success | median gap to optimal |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for s in rows:
        gap = "-" if s.median_gap is None else f"{100 * s.median_gap:.1f} %"
        lines.append(f"| {s.planner} | {s.variant} | {s.population if s.population is not None else '-'} | "
                     f"{s.iterations if s.iterations is not None else '-'} | {s.runs} | {_fmt(s.best)} | "
                     f"{_fmt(s.median)} | {_fmt(s.worst)} | {_fmt(s.median_time_s, 3)} | "
                     f"{100 * s.success_rate:.0f} % | {gap} |")
    return "\n".join(lines)


def convergence_columns(runs: Sequence[Run], mission: str, population: int,
                        iterations: int) -> dict[tuple[str, str], np.ndarray]:
    """Median best cost per iteration for each (planner, variant) at one mission and budget."""
    cols = {}
    for (m, planner, variant, pop, its), rs in group_runs(runs).items():
        if m == mission and pop == population and its == iterations:
            cols[(planner, variant)] = np.median(history_matrix(rs), axis=0)
    return cols


def convergence_table(runs: Sequence[Run], mission: str, population: int, iterations: int) -> str:
    """A Markdown table like the paper's Tables 8-10: median best cost at iterations 1, 5, 10, ..."""
    cols = convergence_columns(runs, mission, population, iterations)
    if not cols:
        return ""
    head = "| iteration | " + " | ".join(f"{p} ({v})" for p, v in cols) + " |"
    lines = [head, "|---:|" + "---:|" * len(cols)]
    for it in report_iterations(iterations):
        vals = [_fmt(float(c[it - 1])) if it - 1 < len(c) else "-" for c in cols.values()]
        lines.append(f"| {it} | " + " | ".join(vals) + " |")
    return "\n".join(lines)


def markdown_report(runs: Sequence[Run], title: str = "Benchmark") -> str:
    """Per mission: the Tables 5-7 style summary and, per budget, the Tables 8-10 style convergence."""
    rows = summarize(runs)
    out = [f"# {title}", ""]
    for mission in dict.fromkeys(r["mission"] for r in runs):
        out += [f"## {mission}", "", summary_table([s for s in rows if s.mission == mission]), ""]
        for m, pop, its in budgets(runs):
            if m == mission and its > 0:
                out += [f"Median best cost per iteration (population {pop}, {its} iterations):", "",
                        convergence_table(runs, mission, pop, its), ""]
    return "\n".join(out)
