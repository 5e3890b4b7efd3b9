"""``uavgso bench``: runs, ordering, parallel = serial = Dask, the JSON fields, tables, plots, checkpoints,
and the cross-planner facts every benchmark must show (nothing beats ``optimal``; ``dijkstra`` is shortest)."""

from __future__ import annotations

import io
import json

import numpy as np
import pytest

from conftest import small_spec
from uavgso import bench
from uavgso.cli.main import main
from uavgso.scenarios import generate
from uavgso.spec import dump_mission

BUDGET = ["--population", "6", "--iterations", "5", "--seeds", "2"]
RUN_FIELDS = {"mission", "planner", "variant", "seed", "population", "iterations", "cost", "reached",
              "evaluations", "elapsed_s", "history"}


@pytest.fixture(scope="module")
def missions(tmp_path_factory):
    d = tmp_path_factory.mktemp("missions")
    wall = [{"type": "box", "min": [2, 0, 0], "max": [2.5, 3.5, 3]}]
    paths = []
    for name, spec in (("walled", small_spec(wall, step=0.5)), ("bugtrap", generate("bugtrap", 0))):
        p = d / f"{name}.yaml"
        p.write_text(dump_mission(spec))
        paths.append(str(p))
    return paths


def bench_json(tmp_path, missions, *extra, name="runs.json"):
    out = tmp_path / name
    assert main(["bench", *missions, *BUDGET, "--json", str(out), *extra]) == 0
    return json.loads(out.read_text())


def without_times(runs):
    return [{k: v for k, v in r.items() if k != "elapsed_s"} for r in runs]


@pytest.fixture(scope="module")
def serial(tmp_path_factory, missions):
    return bench_json(tmp_path_factory.mktemp("serial"), missions, "--jobs", "1", "--variant", "default,paper")


def test_runs_fields_and_order(serial):
    assert all(RUN_FIELDS <= set(r) for r in serial)
    assert set(serial[0]["cost"]) >= {"total", "fuel", "turns", "end"}
    keys = [(r["mission"], r["planner"], r["variant"], r["seed"]) for r in serial]
    # per mission: 4 metaheuristics x 2 variants x 2 seeds, then dijkstra and optimal once each
    assert len(serial) == 2 * (4 * 2 * 2 + 2)
    assert keys[:4] == [("small", "mgso", "default", 0), ("small", "mgso", "default", 1),
                        ("small", "mgso", "paper", 0), ("small", "mgso", "paper", 1)]
    det = [r for r in serial if r["planner"] in ("dijkstra", "optimal")]
    assert len(det) == 4 and all(r["seed"] is None and r["population"] is None for r in det)
    assert {r["variant"] for r in det} == {"first", "exact"}


def test_equal_budgets_and_nothing_beats_optimal(serial):
    for mission in ("small", "bugtrap-0"):
        runs = [r for r in serial if r["mission"] == mission]
        opt = next(r for r in runs if r["planner"] == "optimal")
        assert opt["reached"]
        meta = [r for r in runs if r["population"] is not None]
        assert {r["evaluations"] for r in meta} == {6 * (5 + 1)}
        assert all(r["cost"]["total"] >= opt["cost"]["total"] - 1e-9 for r in runs)
        dij = next(r for r in runs if r["planner"] == "dijkstra")
        reached = [r for r in runs if r["reached"]]
        assert dij["cost"]["length_m"] <= min(r["cost"]["length_m"] for r in reached) + 1e-9
        assert all(len(r["history"]) == 5 for r in meta)


def test_same_results_whatever_jobs(tmp_path, missions, serial):
    parallel = bench_json(tmp_path, missions, "--jobs", "2", "--variant", "default,paper")
    assert without_times(parallel) == without_times(serial)


def test_dask_scheduler_gives_the_same_results(tmp_path, missions, serial):
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(n_workers=1, processes=False, dashboard_address=None) as cluster:
        runs = bench_json(tmp_path, missions, "--variant", "default,paper", "--scheduler", cluster.scheduler_address)
    assert without_times(runs) == without_times(serial)


def test_markdown_and_plots(tmp_path, missions, capsys):
    md, plots = tmp_path / "bench.md", tmp_path / "plots"
    assert main(["bench", missions[0], *BUDGET, "--planners", "mgso,pso,optimal", "--jobs", "1",
                 "--markdown", str(md), "--plot", str(plots)]) == 0
    text = md.read_text()
    assert "## small" in text and "median gap to optimal" in text and "| mgso | default |" in text
    assert "| iteration | mgso (default) | pso (default) |" in text and "| 5 |" in text
    pngs = sorted(p.name for p in plots.iterdir())
    assert pngs == ["small-p6-i5-default-convergence.png"]
    assert (plots / pngs[0]).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert capsys.readouterr().err == ""  # no progress bar when stderr is not a terminal


def test_checkpoint_resumes(tmp_path, missions):
    ck = tmp_path / "ck.jsonl"
    args = [missions[0], "--planners", "pso,optimal", "--jobs", "1", "--checkpoint", str(ck)]
    first = bench_json(tmp_path, args, name="a.json")
    lines = ck.read_text().splitlines()
    assert len(lines) == len(first) == 3
    second = bench_json(tmp_path, args, name="b.json")
    assert second == first and ck.read_text().splitlines() == lines  # nothing ran again
    more = bench_json(tmp_path, args, "--seeds", "3", name="c.json")
    assert without_times(more[:2]) == without_times(first[:2]) and len(ck.read_text().splitlines()) == 4


def test_bad_input_is_one_line_exit_2(tmp_path, missions, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nbounds: [1, 2\n")
    assert main(["bench", missions[0], str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "bad.yaml" in err
    assert main(["bench", str(tmp_path / "missing.yaml")]) == 2
    assert main(["bench", missions[0], "--planners", "mgso,nope"]) == 2
    assert main(["bench", missions[0], "--variant", "fast"]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 3


def test_summaries_and_report_iterations():
    runs = [{"mission": "m", "planner": "pso", "variant": "default", "population": 4, "iterations": 3,
             "cost": {"total": c}, "reached": c < 50, "elapsed_s": 0.1 * k, "history": [c + 2, c + 1, c]}
            for k, c in enumerate((10.0, 12.0, 60.0))]
    runs.append({"mission": "m", "planner": "optimal", "variant": "exact", "population": None,
                 "iterations": None, "cost": {"total": 10.0}, "reached": True, "elapsed_s": 0.5, "history": [10.0]})
    s = {r.planner: r for r in bench.summarize(runs)}
    assert (s["pso"].best, s["pso"].median, s["pso"].worst) == (10.0, 12.0, 60.0)
    assert s["pso"].success_rate == pytest.approx(2 / 3) and s["pso"].median_gap == pytest.approx(0.2)
    assert s["optimal"].median_gap == 0.0
    assert np.allclose(bench.convergence_columns(runs, "m", 4, 3)[("pso", "default")], [14, 13, 12])
    assert bench.report_iterations(40) == [1, 5, 10, 15, 20, 25, 30, 35, 40]
    assert bench.report_iterations(12) == [1, 5, 10, 12] and bench.report_iterations(1) == [1]


def test_bench_runs_a_scenario_file(tmp_path, capsys):
    f = tmp_path / "narrow.yaml"
    assert main(["scenario", "narrow", "--seed", "1", "-o", str(f)]) == 0
    runs = bench_json(tmp_path, [str(f)], "--planners", "bbo,optimal", "--jobs", "1")
    assert [r["mission"] for r in runs] == ["narrow-1"] * 3 and all(r["reached"] for r in runs[-1:])


def _load_script(name):
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "benchmarks" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(f"bench_script_{name}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_paper_script_plan_and_report(tmp_path):
    """benchmarks/paper.py: the experiment's runs, and a report from (synthetic) results."""
    paper = _load_script("paper")
    tasks = paper.experiment_tasks(2)
    assert len({t.key for t in tasks}) == len(tasks) == 6 * (2 * 2 * 4 * 2 + 2) + (2 * 4 * 2 + 2) + 5 * (4 * 2 + 2)
    assert {(t.population, t.iterations) for t in tasks if t.mission == "map2"} == {(20, 25), (30, 40), (None, None)}
    rng = np.random.default_rng(0)
    runs = []
    for t in tasks:
        h = list(np.sort(rng.uniform(250, 400, t.iterations or 1))[::-1])
        runs.append({"mission": t.mission, "planner": t.planner, "variant": t.variant or "exact",
                     "seed": t.seed, "population": t.population, "iterations": t.iterations,
                     "cost": {"total": h[-1]}, "reached": True, "elapsed_s": 0.1, "history": h})
    out = tmp_path / "docs" / "benchmarks.md"
    paper.write_report(runs, out, out.parent / "images", 2, 1, None)
    text = out.read_text()
    for needle in ("### Table 5", "### Table 10", "308.20", "319.90", "**Headline.**", "## 2-D threat map",
                   "## Generated scenarios", "### large-0",
                   "](images/map2-paper-profile-p30-i40-paper-convergence.png)"):
        assert needle in text
    assert len(list((out.parent / "images").glob("*.png"))) == 6 * 2 * 2 + 2 + 5  # + one per scenario


def test_scale_script_parameter_plan():
    scale = _load_script("scale")
    tasks = scale.param_tasks(1, maps=(1,), study={"population": [10, 25], "rho": [0.4, 0.9], "k2": [1.0, 5.0]})
    keys = [t.key for t in tasks]
    assert len(keys) == len(set(keys))
    # optimal on map1 and map1[k2=5]; mgso x 2 variants: base, population 10, rho 0.9, k2 5
    assert sum(t.planner == "optimal" for t in tasks) == 2 and sum(t.planner == "mgso" for t in tasks) == 8
    assert {t.params for t in tasks} == {(), (("rho", 0.9),)}


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_the_progress_bar_draws_on_a_terminal_only():
    for stream, drawn in ((io.StringIO(), False), (_Terminal(), True)):
        with bench.progress_bar(3, stream) as bar:
            bar.update(2)
            bar.update()
        text = stream.getvalue()
        assert ("3/3" in text and "bench" in text) is drawn
        assert drawn or text == ""


def test_a_log_gets_a_plain_line_every_so_many_runs():
    stream = io.StringIO()
    with bench.progress_bar(7, stream, label="paper", lines_every=3) as bar:
        bar.update(2)  # e.g. the runs a checkpoint already holds
        for _ in range(5):
            bar.update()
    assert stream.getvalue() == "paper: 3/7 runs\npaper: 6/7 runs\npaper: 7/7 runs\n"
    with bench.progress_bar(7, _Terminal(), lines_every=3) as bar:  # a terminal gets the bar instead
        bar.update(7)
