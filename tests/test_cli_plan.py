"""`uavgso plan`: the JSON contract, the human summary, and one-line errors with documented exit codes."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from conftest import MISSIONS
from uavgso.cli.main import main
from uavgso.geometry import World
from uavgso.mission_file import load_mission

FAST = ["--population", "10", "--iterations", "10"]


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_plan_json_contract(capsys):
    code, out, err = run(capsys, "plan", str(MISSIONS / "map1.yaml"), "--json", "--seed", "3", *FAST)
    assert code == 0, err
    d = json.loads(out)
    for key in ("status", "planner", "seed", "cost", "reached", "path", "waypoints", "trajectory", "elapsed_s"):
        assert key in d
    assert d["status"] == "success" and d["reached"] is True and d["planner"] == "mgso" and d["seed"] == 3
    assert set(d["cost"]) >= {"total", "fuel", "turns", "end"}
    traj = d["trajectory"]
    assert set(traj) >= {"duration_s", "max_speed_m_s", "max_accel_m_s2", "min_clearance_m", "samples"}
    world = World.from_spec(load_mission(MISSIONS / "map1.yaml"))
    path, wps = np.array(d["path"]), np.array(d["waypoints"])
    assert world.path_free(path) and world.path_free(wps)
    assert np.allclose(wps[0], [0, -4, 1]) and np.allclose(wps[-1], [2, 17, 3])
    samples = np.array(traj["samples"])
    assert samples.shape[1] == 4 and np.allclose(np.diff(samples[:, 0])[:-1], 0.1)
    assert samples[-1, 0] == pytest.approx(traj["duration_s"])
    assert world.points_free(samples[:, 1:]).all()
    vehicle = load_mission(MISSIONS / "map1.yaml").vehicle
    assert traj["max_speed_m_s"] <= vehicle.max_speed_m_s + 1e-9
    assert traj["max_accel_m_s2"] <= vehicle.max_accel_m_s2 + 1e-9


@pytest.mark.parametrize("planner", ["optimal", "dijkstra"])
def test_plan_other_planners(capsys, planner):
    code, out, _ = run(capsys, "plan", str(MISSIONS / "map2.yaml"), "--planner", planner, "--json")
    assert code == 0 and json.loads(out)["planner"] == planner


def test_plan_human_summary(capsys):
    code, out, _ = run(capsys, "plan", str(MISSIONS / "map1.yaml"), *FAST)
    assert code == 0 and "map1: mgso (default)" in out and "waypoints" in out


def _write(tmp_path, **changes):
    data = yaml.safe_load((MISSIONS / "map1.yaml").read_text())
    data.update(changes)
    f = tmp_path / "m.yaml"
    f.write_text(yaml.safe_dump(data))
    return str(f)


@pytest.mark.parametrize("changes, code, words", [
    ({"start": [1, 2.2, 1]}, 2, "start"),  # inside obstacle 1
    ({"goal": [30, 0, 1]}, 2, "outside the bounds"),
    ({"vehicle": {"speed": 1}}, 2, "vehicle.speed"),
    ({"grid": {"step_m": 0.001}}, 2, "max_memory_mb"),
    ({"obstacles": [{"type": "box", "min": [0, 5, 0], "max": [10, 6, 6]}]}, 6, "unreachable"),
    ({"planner": {"algorithm": "mgso", "rhoo": 1}}, 2, "planner.rhoo"),
    ({"planner": {"algorithm": "mgso", "population": 1_000_000_000}}, 2, "planner.population 1000000000"),
    ({"vehicle": {"max_accel_m_s2": 1e300}}, 2, "vehicle.max_accel_m_s2"),
])
def test_bad_input_one_line_error(tmp_path, capsys, changes, code, words):
    rc, out, err = run(capsys, "plan", _write(tmp_path, **changes))
    assert rc == code
    assert words in err and err.count("\n") == 1 and "Traceback" not in err


def test_incomplete_plan_exits_6_with_json(tmp_path, capsys):
    f = _write(tmp_path, planner={"algorithm": "mgso", "population": 2, "iterations": 0, "variant": "paper",
                                  "nv_max": 0, "seed": 4})
    rc, out, err = run(capsys, "plan", f, "--json")
    assert rc == 6 and "did not reach the goal" in err
    d = json.loads(out)
    assert d["status"] == "incomplete" and d["reached"] is False and d["cost"]["end"] > 0


def test_usage_errors_exit_2(capsys):
    assert run(capsys, "plan")[0] == 2
    assert run(capsys, "plan", str(MISSIONS / "map1.yaml"), "--planner", "astar")[0] == 2
    assert run(capsys)[0] == 2


def test_plan_json_adds_the_flight_path_and_the_trajectory_certificate(capsys):
    code, out, err = run(capsys, "plan", str(MISSIONS / "map2.yaml"), "--json", "--planner", "optimal")
    assert code == 0, err
    d = json.loads(out)
    assert d["paper_cost"] == d["cost"]["total"] and d["grid_path_length_m"] == d["cost"]["length_m"]
    wps = np.array(d["waypoints"])
    assert d["flown_length_m"] == pytest.approx(float(np.sum(np.linalg.norm(np.diff(wps, axis=0), axis=1))), abs=1e-5)
    assert d["flown_length_m"] < d["grid_path_length_m"]
    fp = d["flight_path"]
    assert fp["mode"] == "shortest" and fp["length_m"] == d["flown_length_m"] and fp["standoff_m"] > 0
    traj = d["trajectory"]
    assert traj["mode"] == "smooth" and traj["within_limits"] is True and traj["stops"] == 0
    assert traj["certified_limits"] == ["speed", "accel", "jerk", "climb", "descent"]
    vehicle = load_mission(MISSIONS / "map2.yaml").vehicle
    assert traj["limits"]["jerk_m_s3"] == vehicle.max_jerk_m_s3
    assert traj["max_jerk_m_s3"] <= vehicle.max_jerk_m_s3 and traj["max_descent_m_s"] <= vehicle.max_descent_m_s
    world = World.from_spec(load_mission(MISSIONS / "map2.yaml"))
    assert world.path_free(wps) and world.points_free(np.array(traj["samples"])[:, 1:]).all()


def test_plan_with_the_papers_pipeline(tmp_path, capsys):
    f = _write(tmp_path, flight={"path": "paper", "trajectory": "paper"})
    code, out, err = run(capsys, "plan", f, "--json", *FAST)
    assert code == 0, err
    d = json.loads(out)
    assert d["flight_path"]["source"] == "grid" and d["trajectory"]["mode"] == "rest"
    assert d["trajectory"]["stops"] == len(d["waypoints"]) - 2


@pytest.mark.parametrize("changes, words", [
    ({"flight": {"trajectory": "spline"}}, "flight.trajectory"),
    ({"flight": {"path": "straight"}}, "flight.path"),
    ({"flight": {"standoff_m": -1}}, "flight.standoff_m"),
    ({"vehicle": {"max_jerk_m_s3": 0}}, "vehicle.max_jerk_m_s3"),
    ({"vehicle": {"max_descent_m_s": -1}}, "vehicle.max_descent_m_s"),
])
def test_bad_flight_and_vehicle_keys_are_one_line_errors(tmp_path, capsys, changes, words):
    rc, _, err = run(capsys, "plan", _write(tmp_path, **changes))
    assert rc == 2 and words in err and err.count("\n") == 1
