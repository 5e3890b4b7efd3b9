"""Scenario generators: deterministic per seed, valid missions, start and goal free, connected and solvable."""

from __future__ import annotations

import numpy as np
import pytest

from uavgso.cli.main import main
from uavgso.errors import UsageError
from uavgso.pipeline import solve
from uavgso.problem import build_problem
from uavgso.scenarios import SCENARIOS, generate
from uavgso.spec import dump_mission
from uavgso.mission_file import load_mission

SMALL = ("forest", "urban", "narrow", "bugtrap")


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_deterministic_per_seed(name):
    a, b = generate(name, 4), generate(name, 4)
    assert a == b and dump_mission(a) == dump_mission(b)
    assert generate(name, 5).obstacles != a.obstacles
    assert a.name == f"{name}-4"


@pytest.mark.parametrize("name", SMALL)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_valid_and_solvable(name, seed):
    spec = generate(name, seed)
    problem = build_problem(spec)  # start and goal free and connected, or it raises
    assert problem.world.points_free(np.array([spec.start, spec.goal])).all()
    r = solve(spec, "optimal", problem=problem)
    assert r.reached and r.cost.total > 0
    m = solve(spec, "mgso", 0, problem, population=6, iterations=4)
    assert problem.world.points_free(m.path).all()


def test_scenarios_have_their_shape():
    narrow = generate("narrow", 0)
    problem = build_problem(narrow)
    g = problem.grid
    wall_x = [i for i in range(g.shape[0]) if g.blocked[i].mean() > 0.9]
    assert wall_x and all(g.blocked[i].sum() < g.blocked[i].size for i in wall_x)  # a wall with a hole
    assert 1 <= (~g.blocked[wall_x[0]]).sum() <= 4 * 4
    trap = generate("bugtrap", 0)
    assert len(trap.obstacles) == 3 and trap.start[0] < trap.obstacles[1].min[0] < trap.goal[0]
    assert {o.type for o in generate("forest", 0).obstacles} == {"cylinder"}
    heights = {o.max[2] for o in generate("urban", 0).obstacles}
    assert len(heights) > 2


def test_large_is_large_and_connected():
    spec = generate("large", 0)
    lo, hi = np.array(spec.bounds.min), np.array(spec.bounds.max)
    assert ((hi - lo) >= [200, 200, 50]).all() and spec.grid.step_m == 1.0
    assert {o.type for o in spec.obstacles} == {"box", "cylinder"}
    problem = build_problem(spec)
    assert problem.grid.n_points > 2_000_000


def test_cli_writes_a_loadable_file(tmp_path, capsys):
    out = tmp_path / "forest.yaml"
    assert main(["scenario", "forest", "--seed", "2", "-o", str(out)]) == 0
    assert load_mission(out) == generate("forest", 2)
    assert main(["scenario", "urban", "--seed", "1"]) == 0
    assert "name: urban-1" in capsys.readouterr().out
    assert main(["scenario", "volcano"]) == 2
    with pytest.raises(UsageError):
        generate("volcano", 0)
