"""``uavgso demo`` end to end in a temporary directory: every stage, the files, the summary; and a failing
stage ends the demo with that stage's exit code."""

from __future__ import annotations

import json
import re
import time
from pathlib import Path

import yaml

from uavgso.cli.main import main
from uavgso.mission.planfile import read_plan

MISSIONS = Path(__file__).resolve().parent.parent / "missions"


def test_demo_runs_every_stage_and_writes_the_plan_and_the_picture(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    started = time.monotonic()
    code = main(["demo"])
    took = time.monotonic() - started
    out, err = capsys.readouterr()
    assert code == 0, out + err
    stage_lines = [line for line in out.splitlines() if line.startswith("[")]
    assert [line.split("]")[0] for line in stage_lines] == [f"[{i}/7" for i in range(1, 8)]
    assert all(line.rstrip().endswith("s)") and " ... ok (" in line for line in stage_lines)
    reached = re.search(r"AUTO: (\d+)/(\d+) positional items reached", out)
    assert reached and reached.group(1) == reached.group(2) and "landed and disarmed" in out
    assert "verified=True" in out
    assert "offboard flight (pymavlink, px4): completed" in out and "goal: reached" in out
    plan_path = tmp_path / "uavgso-demo" / "map1.plan"
    picture = tmp_path / "uavgso-demo" / "flight.png"
    assert read_plan(plan_path).autopilot == "px4"
    assert json.loads(plan_path.read_text())["fileType"] == "Plan"
    assert picture.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and picture.stat().st_size > 20_000
    assert took < 45


def test_demo_stops_at_a_failing_stage_with_its_exit_code(capsys, tmp_path):
    spec = yaml.safe_load((MISSIONS / "map1.yaml").read_text())
    spec["planner"]["iterations"] = 0
    spec["planner"]["population"] = 1
    spec["planner"]["algorithm"] = "pso"  # one random particle: it does not reach the goal
    mission = tmp_path / "hopeless.yaml"
    mission.write_text(yaml.safe_dump(spec))
    code = main(["demo", "--mission", str(mission), "--output-dir", str(tmp_path / "out")])
    out, err = capsys.readouterr()
    assert code == 6, out + err
    assert "[2/7] plan      FAILED: " in out and "[3/7]" not in out
    assert err.count("uavgso: error:") == 1
