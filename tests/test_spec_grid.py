"""Mission files, the voxel grid and the problem builder: validation, geometry conventions, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import MISSIONS, small_spec
from uavgso.errors import MissionFileError, PlanningError
from uavgso.geometry import World
from uavgso.grid import build_grid
from uavgso.problem import build_problem
from uavgso.spec import dump_mission
from uavgso.mission_file import load_mission, parse_mission


@pytest.mark.parametrize("path", sorted(MISSIONS.glob("*.yaml")), ids=lambda p: p.stem)
def test_shipped_missions_load_and_build(path):
    spec = load_mission(path)
    problem = build_problem(spec)
    assert problem.grid.is_free(problem.start_idx) and problem.grid.is_free(problem.goal_idx)
    assert load_mission(path) == parse_mission(__import__("yaml").safe_load(dump_mission(spec)))


@pytest.mark.parametrize("change, expect", [
    ({"vehicle": {"max_speed": 3}}, "vehicle.max_speed"),
    ({"grid": {}}, "grid"),
    ({"obstacles": [{"type": "box", "min": [0, 0, 0]}]}, "obstacles.0.box.max"),
    ({"obstacles": [{"type": "cone"}]}, "obstacles.0"),
    ({"bounds": {"min": [0, 0, 0], "max": [-1, 5, 3]}}, "bounds"),
    ({"cost": {"fuel": "gallons"}}, "cost.fuel"),
])
def test_bad_keys_are_named(change, expect):
    base = small_spec().model_dump(mode="json")
    base.update(change)
    with pytest.raises(MissionFileError, match=expect.replace(".", r"\.")):
        parse_mission(base)


def test_malformed_yaml_and_missing_file(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: [unclosed\n")
    with pytest.raises(MissionFileError, match="not valid YAML"):
        load_mission(bad)
    with pytest.raises(MissionFileError, match="cannot read"):
        load_mission(tmp_path / "missing.yaml")
    (tmp_path / "list.yaml").write_text("- 1\n- 2\n")
    with pytest.raises(MissionFileError, match="mapping"):
        load_mission(tmp_path / "list.yaml")


def test_start_inside_obstacle_outside_bounds_and_touching():
    box = {"type": "box", "min": [1, 1, 0], "max": [2, 2, 3]}
    with pytest.raises(MissionFileError, match="start.*inside or on an obstacle"):
        build_problem(small_spec([box], start=(1.5, 1.5, 1)))
    with pytest.raises(MissionFileError, match="start.*on an obstacle"):
        build_problem(small_spec([box], start=(1.0, 1.5, 1)))  # on the face: closed sets
    with pytest.raises(MissionFileError, match="goal.*outside the bounds"):
        build_problem(small_spec([box], goal=(6, 5, 3)))
    with pytest.raises(MissionFileError, match="start.*inflated"):
        build_problem(small_spec([box], start=(0.9, 1.5, 1), margin=0.2))


def test_unreachable_goal_is_a_planning_error():
    wall = {"type": "box", "min": [2, 0, 0], "max": [2.2, 5, 3]}
    with pytest.raises(PlanningError, match="unreachable"):
        build_problem(small_spec([wall]))


def test_grid_that_does_not_fit_is_refused_before_allocating():
    spec = small_spec(bounds=((0, 0, 0), (2000, 2000, 500)), goal=(1, 1, 1), step=0.1)
    with pytest.raises(MissionFileError, match="max_memory_mb"):
        build_grid(spec)


def test_touching_is_a_collision_on_grid_and_segments():
    spec = small_spec([{"type": "box", "min": [1, 1, 0], "max": [2, 2, 1]}])
    world = World.from_spec(spec)
    grid = build_grid(spec, world)
    assert not grid.is_free(grid.nearest_index(np.array([1.0, 1.5, 1.0])))  # a corner/face point
    assert not world.segments_free(np.array([0, 1, 0.5]), np.array([5, 1, 0.5]))[0]  # grazes a face
    assert world.segments_free(np.array([0, 0.99, 0.5]), np.array([5, 0.99, 0.5]))[0]


def test_inflation_grows_boxes_and_cylinders():
    spec = small_spec([{"type": "box", "min": [1, 1, 0], "max": [2, 2, 1]},
                       {"type": "cylinder", "center": [4, 4], "radius_m": 0.5, "z": [0, 1]}], margin=0.25)
    world = World.from_spec(spec)
    assert not world.points_free(np.array([[0.75, 1.5, 0.5]])).any()
    assert world.points_free(np.array([[0.74, 1.5, 0.5]])).all()
    assert not world.points_free(np.array([[4.75, 4, 1.25]])).any()
    assert world.points_free(np.array([[4.0, 4.0, 1.26]])).all()


@pytest.mark.parametrize("trial", range(12))
def test_every_move_between_free_grid_points_is_clear(trial):
    """Thin boxes and cylinder rims between grid points must not leak through the 6-connected graph."""
    rng = np.random.default_rng(trial)
    obs = []
    for _ in range(6):
        if rng.random() < 0.5:
            lo = rng.uniform(0, 5, 3)
            obs.append({"type": "box", "min": lo.tolist(), "max": (lo + rng.uniform(0.01, 1.2, 3)).tolist()})
        else:
            obs.append({"type": "cylinder", "center": rng.uniform(0, 5, 2).tolist(),
                        "radius_m": float(rng.uniform(0.05, 1.2)), "z": sorted(rng.uniform(0, 3, 2).tolist())})
    spec = small_spec(obs, step=float(rng.choice([0.1, 0.25, 0.3])), margin=float(rng.uniform(0, 0.2)))
    world = World.from_spec(spec)
    grid = build_grid(spec, world)
    free = ~grid.blocked
    assert world.points_free(grid.point(np.argwhere(free))).all()
    for ax in range(3):
        lo = [slice(None)] * 3
        hi = [slice(None)] * 3
        lo[ax], hi[ax] = slice(0, -1), slice(1, None)
        a = np.argwhere(free[tuple(lo)] & free[tuple(hi)])
        b = a.copy()
        b[:, ax] += 1
        assert world.segments_free(grid.point(a), grid.point(b)).all()


def test_paper_profile_grid_matches_notes():
    spec = load_mission(MISSIONS / "map1-paper-profile.yaml")
    grid = build_grid(spec)
    assert grid.shape == (101, 251, 13)
    assert np.allclose(grid.step, [0.1, 0.1, 0.5])


def test_bundled_demo_mission_is_map1():
    """uavgso/data/map1.yaml (installed with the package for `uavgso demo`) must not drift from missions/: it is
    Map 1 as flown (missions/flight/map1.yaml, named map1), the paper's map with the flight margins."""
    import yaml

    def load(path):
        return yaml.safe_load(path.read_text())

    bundled = load(MISSIONS.parent / "uavgso" / "data" / "map1.yaml")
    assert bundled == {**load(MISSIONS / "flight" / "map1.yaml"), "name": "map1"}
    margins = ("safety_margin_m", "flight")
    paper = load(MISSIONS / "map1.yaml")
    assert {k: v for k, v in bundled.items() if k not in margins} == \
        {k: v for k, v in paper.items() if k not in margins}


@pytest.mark.parametrize("planner", ["mgso", "pso", "iba", "bbo"])
def test_a_runaway_swarm_is_refused_by_the_memory_guard_before_it_starts(map1, map1_problem, planner):
    """The guard covers the planner's working set too (docs/mission-files.md, grid.max_memory_mb): a
    population of 10^9 is refused at once, not grown into 16 MB/s until the machine runs out."""
    from uavgso.pipeline import planner_for, solve

    with pytest.raises(MissionFileError, match="planner.population 1000000000.*grid.max_memory_mb"):
        solve(map1, planner, 0, map1_problem, population=10**9)
    with pytest.raises(MissionFileError, match="planner.iterations 1000000000"):
        solve(map1, planner, 0, map1_problem, iterations=10**9)
    budget = planner_for(map1, planner).working_set_bytes(map1_problem) / 2**20
    assert 0.1 < budget < 50  # the mission's own budget is far inside the limit


def test_the_local_search_memo_is_bounded_and_forgetting_changes_nothing(map1, map1_problem, monkeypatch):
    import numpy as np

    from uavgso.pipeline import planner_for
    from uavgso.planners import swarm

    full = planner_for(map1, "mgso", iterations=8).solve(map1_problem, np.random.default_rng(4))
    contexts = []
    original = swarm.SwarmContext.__init__

    def spy(self, *args, **kwargs):
        original(self, *args, **kwargs)
        contexts.append(self)

    monkeypatch.setattr(swarm.SwarmContext, "__init__", spy)
    monkeypatch.setattr(swarm, "ls_cache_entries", lambda population: 3)
    small = planner_for(map1, "mgso", iterations=8).solve(map1_problem, np.random.default_rng(4))
    assert len(contexts[0]._ls_cache) <= 3 and contexts[0].evaluations > 100
    assert np.array_equal(small.path_idx, full.path_idx) and small.cost == full.cost and small.history == full.history
