"""``uavgso fly`` and ``uavgso fake-autopilot --sim``: reports, one-line errors, exit codes, Ctrl-C.

The vehicle is the simulated one, in this process, on a loopback UDP port, 5x faster than real time;
one test runs ``uavgso fly`` in a subprocess to send it a real SIGINT.
"""

from __future__ import annotations

import os

os.environ.setdefault("MAVLINK20", "1")

import json  # noqa: E402
import signal  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import threading  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import pytest  # noqa: E402

from uavgso.cli.main import main  # noqa: E402
from uavgso.sim.faults import FaultConfig  # noqa: E402
from uavgso.autopilot import modes  # noqa: E402
from uavgso.offboard.testing import sim_at_start  # noqa: E402

MISSION = Path(__file__).resolve().parent.parent / "missions" / "flight" / "map1.yaml"
SPEEDUP = "5"


@pytest.fixture(scope="module")
def plan_json(tmp_path_factory) -> Path:
    """The JSON of ``uavgso plan --json``, as a user would save it."""
    out = subprocess.run([sys.executable, "-m", "uavgso", "plan", str(MISSION), "--json"], capture_output=True,
                         text=True, timeout=120, check=True)
    path = tmp_path_factory.mktemp("plan") / "plan.json"
    path.write_text(out.stdout)
    return path


def fly_args(fake, *more: str) -> list[str]:
    return ["fly", str(MISSION), "--connection", fake.gcs_address, "--arm", "--speedup", SPEEDUP, *more]


def one_line_error(err: str) -> str:
    lines = [line for line in err.splitlines() if line.startswith("uavgso: error:")]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def test_fly_a_saved_plan_prints_the_report(capsys, map1_flight, plan_json):
    fake, sim = sim_at_start(map1_flight, "px4")
    with fake:
        code = main(fly_args(fake, "--plan-json", str(plan_json), "--trajectory", "smooth"))
    out, err = capsys.readouterr()
    assert code == 0, err
    assert "offboard flight (pymavlink, px4): completed" in out
    assert "tracking error: max" in out and "min clearance" in out and "goal: reached" in out
    assert "fly: armed" in err and "fly: took off to 1.0 m" in err
    assert "offboard trajectory" in err and "m to go, tracking error" in err  # progress lines (not a tty)
    assert modes.is_holding("px4", sim.mode)
    saved = json.loads(plan_json.read_text())
    assert f"{saved['trajectory']['duration_s']:.1f} s of trajectory" in out


def test_fly_json_report_with_mavsdk(capsys, map1_flight, plan_json):
    fake, sim = sim_at_start(map1_flight, "ardupilot")
    with fake:
        code = main(fly_args(fake, "--plan-json", str(plan_json), "--backend", "mavsdk", "--json"))
    out, err = capsys.readouterr()
    assert code == 0, err
    report = json.loads(out)
    assert report["backend"] == "mavsdk" and report["autopilot"] == "ardupilot" and report["reached_goal"]
    assert report["tracking_max_m"] < 0.4 and report["outcome"] == "completed"
    assert sim.mode == "BRAKE"  # MAVSDK's hold on ArduPilot


def test_link_loss_is_a_one_line_error_with_exit_7(capsys, map1_flight, plan_json):
    fake, sim = sim_at_start(map1_flight, "px4")

    def cut() -> None:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            if sim.mode == "OFFBOARD" and len(sim.setpoints) > 150:
                fake.faults = FaultConfig(drop_in=1.0, drop_out=1.0)
                return
            time.sleep(0.002)

    with fake:
        threading.Thread(target=cut, daemon=True).start()
        code = main(fly_args(fake, "--plan-json", str(plan_json), "--link-timeout-s", "0.5"))
        time.sleep(0.3)
    out, err = capsys.readouterr()
    assert code == 7 and out == ""
    line = one_line_error(err)
    assert "link lost: nothing heard from the vehicle for" in line and "into the trajectory" in line
    assert sim.mode == "AUTO.LOITER"


def test_wrong_speedup_is_refused_before_the_mode_switch(capsys, map1_flight, plan_json):
    fake, sim = sim_at_start(map1_flight, "px4")
    with fake:
        code = main(["fly", str(MISSION), "--connection", fake.gcs_address, "--arm", "--speedup", "1",
                     "--plan-json", str(plan_json)])
    _, err = capsys.readouterr()
    assert code == 2
    assert "clock runs at" in one_line_error(err) and "--speedup 5" in err
    assert not any(c.command == 176 and int(c.params[1]) == 6 for c in sim.commands)  # never asked for OFFBOARD


def test_fly_usage_errors(capsys, map1_flight, plan_json, tmp_path):
    assert main(["fly", str(MISSION), "--connection", "udpout:127.0.0.1:9", "--rate-hz", "1"]) == 2
    assert "--rate-hz must be at least 2" in one_line_error(capsys.readouterr()[1])
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"mission": "map2", "waypoints": [[0, 0, 1]]}))
    assert main(["fly", str(MISSION), "--connection", "udpout:127.0.0.1:9", "--plan-json", str(bad)]) == 2
    assert "planned for mission 'map2'" in one_line_error(capsys.readouterr()[1])


def test_unarmed_vehicle_without_arm_is_refused(capsys, map1_flight, plan_json):
    fake, _ = sim_at_start(map1_flight, "px4")
    with fake:
        code = main(["fly", str(MISSION), "--connection", fake.gcs_address, "--speedup", SPEEDUP,
                     "--plan-json", str(plan_json)])
    assert code == 7
    assert "not armed" in one_line_error(capsys.readouterr()[1])


@pytest.mark.parametrize("sig,code,said", [(signal.SIGINT, 130, "interrupted"),
                                           (signal.SIGTERM, 143, "terminated (SIGTERM)")], ids=["SIGINT", "SIGTERM"])
def test_ctrl_c_or_sigterm_commands_hold_then_stops_the_stream(map1_flight, plan_json, sig, code, said):
    fake, sim = sim_at_start(map1_flight, "px4")
    with fake:
        proc = subprocess.Popen([sys.executable, "-m", "uavgso", *fly_args(fake, "--plan-json", str(plan_json))],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            deadline = time.monotonic() + 60
            while not (sim.mode == "OFFBOARD" and len(sim.setpoints) > 120) and time.monotonic() < deadline:
                time.sleep(0.005)
            assert sim.mode == "OFFBOARD"
            proc.send_signal(sig)
            out, err = proc.communicate(timeout=30)
        finally:
            if proc.poll() is None:
                proc.kill()
        time.sleep(0.3)
        count_after = len(sim.setpoints)
        time.sleep(0.2)
        assert len(sim.setpoints) == count_after  # the stream has stopped
    assert proc.returncode == code, err
    assert f"uavgso: {said}: the vehicle was commanded to hold" in err and "Traceback" not in err
    assert sim.mode == "AUTO.LOITER" and sim.modes[-1].reason == "DO_SET_MODE"  # commanded, not a failsafe
    assert sim.setpoints[-1].vehicle_s >= sim.modes[-1].vehicle_s - 0.05  # streamed until hold was in
    after = [s for s in sim.setpoints if s.vehicle_s > sim.modes[-1].vehicle_s]
    assert len(after) <= 2, [s.vehicle_s for s in after]  # and stopped once the vehicle said it was


def test_fake_autopilot_sim_runs_for_a_while(capsys):
    code = main(["fake-autopilot", "--connection", "udpin:127.0.0.1:0", "--sim", "--speedup", "3",
                 "--at-start", str(MISSION), "--duration-s", "0.3"])
    err = capsys.readouterr()[1]
    assert code == 0 and "simulated px4 vehicle (speed-up 3x)" in err
    assert main(["fake-autopilot", "--connection", "udpin:127.0.0.1:0", "--speedup", "3"]) == 2
