"""``uavgso upload | download | clear | fake-autopilot``: results, exit codes and one-line errors.

The commands run in-process through ``uavgso.cli.main.main`` against an in-process fake autopilot; one
test runs the real console entry point in a subprocess.
"""

from __future__ import annotations

import io
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from uavgso.cli.link_cmds import _Progress
from uavgso.cli.main import main
from uavgso.sim.fake_autopilot import FakeAutopilot
from uavgso.sim.faults import FaultConfig
from uavgso.sim.testing import free_udp_port, sample_fence, sample_mission
from uavgso.link.verify import diff_items
from uavgso.sim.vehicle_state import DEFAULT_HOME
from uavgso.mission.items import MavCmd, MavFrame, MavMissionResult, MissionPlan, MissionType
from uavgso.mission.planfile import read_plan, write_plan
from uavgso.autopilot.profiles import ARDUPILOT, profile_for
from uavgso.mission.source import load_mission_plan

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture
def plan_file(tmp_path) -> Path:
    plan = MissionPlan(mission=sample_mission(6, "px4"), fence=sample_fence(), home=DEFAULT_HOME, autopilot="px4")
    return write_plan(plan, tmp_path / "mission.plan")


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def one_line_error(err: str) -> str:
    lines = [line for line in err.splitlines() if line.startswith("uavgso: error:")]
    assert len(lines) == 1 and "Traceback" not in err
    return lines[0]


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_upload_verifies_and_prints_one_result_line(capsys, plan_file, flavour):
    with FakeAutopilot(flavour) as vehicle:
        code, out, err = run(capsys, "upload", str(plan_file), "--connection", vehicle.gcs_address)
        stored = vehicle.state.lists
    assert code == 0, err
    assert out.count("\n") == 1 and "(verified)" in out and f"to {flavour} system 1" in out
    expected = read_plan(plan_file, autopilot=flavour)
    assert diff_items(expected.mission, stored[MissionType.MISSION], skip_home=flavour == "ardupilot",
                      profile=profile_for(flavour)) == []
    assert len(stored[MissionType.FENCE]) == len(expected.fence) == 4


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_upload_of_map1_verifies_and_the_vehicle_holds_it_as_compiled(capsys, flavour):
    """The reported bug: ``upload missions/map1.yaml --autopilot ardupilot`` failed its own verification
    (exit 5) on real ArduPilot. The fake stores items as ArduPilot does, so this would have caught it."""
    mission = str(ROOT / "missions" / "map1.yaml")
    with FakeAutopilot(flavour) as vehicle:
        code, out, err = run(capsys, "upload", mission, "--connection", vehicle.gcs_address, "--autopilot", flavour)
        stored = vehicle.state.lists[MissionType.MISSION]
    assert code == 0, err
    assert "(verified)" in out and "4 fence items" in out
    compiled = load_mission_plan(mission, autopilot=flavour).mission
    assert diff_items(compiled, stored, skip_home=flavour == "ardupilot", profile=profile_for(flavour)) == []
    # Compared as sent, only what ArduPilot ignores differs: the acceptance radius, and frame 2 of the
    # items without a location (it returns 0); frames, yaw and centimetre altitudes are kept as compiled.
    raw = {(d.field, int(compiled[d.seq].command)) for d in diff_items(compiled, stored, skip_home=True)}
    assert raw <= ({("param2", 16), ("frame", 178), ("frame", 20)} if flavour == "ardupilot" else set())


def test_upload_no_verify(capsys, plan_file):
    with FakeAutopilot("px4", faults=FaultConfig(tamper_seq=1)) as vehicle:
        code, out, _ = run(capsys, "upload", str(plan_file), "--connection", vehicle.gcs_address, "--no-verify",
                           "--autopilot", "px4")
    assert code == 0 and "(not verified)" in out


def test_download_writes_a_plan_that_reads_back_equal(capsys, plan_file, tmp_path):
    with FakeAutopilot("ardupilot") as vehicle:
        assert run(capsys, "upload", str(plan_file), "--connection", vehicle.gcs_address)[0] == 0
        out_file = tmp_path / "onboard.plan"
        code, out, err = run(capsys, "download", "--connection", vehicle.gcs_address, "-o", str(out_file))
    assert code == 0, err
    assert str(out_file) in out
    sent, back = read_plan(plan_file, autopilot="ardupilot"), read_plan(out_file)
    assert back.autopilot == "ardupilot" and back.home == DEFAULT_HOME
    assert diff_items(sent.mission, back.mission, skip_home=True, profile=ARDUPILOT) == []
    assert len(back.fence) == len(sent.fence)


def test_clear(capsys, plan_file):
    with FakeAutopilot("px4") as vehicle:
        run(capsys, "upload", str(plan_file), "--connection", vehicle.gcs_address)
        code, out, _ = run(capsys, "clear", "--connection", vehicle.gcs_address)
        assert code == 0 and "cleared mission, fence, rally" in out
        assert all(items == () for items in vehicle.state.lists.values())


def test_exit_2_for_a_malformed_connection_string(capsys, plan_file):
    code, out, err = run(capsys, "upload", str(plan_file), "--connection", "udp:nowhere")
    assert code == 2 and out == ""
    assert "accepted forms" in one_line_error(err)


def test_exit_2_for_a_missing_mission_file_before_connecting(capsys, tmp_path):
    code, _, err = run(capsys, "upload", str(tmp_path / "nope.plan"), "--connection",
                       f"udpout:127.0.0.1:{free_udp_port()}", "--autopilot", "px4", "--timeout-s", "30")
    assert code == 2
    one_line_error(err)


def test_exit_2_for_missing_options(capsys):
    code, out, err = run(capsys, "download", "--connection", "udpin:0.0.0.0:14550")  # no -o
    assert code == 2 and out == ""
    assert "-o/--output" in err


def test_exit_3_without_heartbeat(capsys, plan_file):
    code, _, err = run(capsys, "upload", str(plan_file), "--connection", f"udpout:127.0.0.1:{free_udp_port()}",
                       "--timeout-s", "0.3")
    assert code == 3
    assert "no heartbeat" in one_line_error(err)


def test_exit_4_with_the_vehicles_reason(capsys, plan_file):
    faults = FaultConfig(reject=MavMissionResult.DENIED, reject_text="Mission upload denied: armed")
    with FakeAutopilot("px4", faults=faults) as vehicle:
        code, out, err = run(capsys, "upload", str(plan_file), "--connection", vehicle.gcs_address)
    assert code == 4 and out == ""
    line = one_line_error(err)
    assert "MAV_MISSION_DENIED" in line and "Mission upload denied: armed" in line


def test_exit_5_when_the_read_back_differs(capsys, plan_file):
    with FakeAutopilot("px4", faults=FaultConfig(tamper_seq=3)) as vehicle:
        code, _, err = run(capsys, "upload", str(plan_file), "--connection", vehicle.gcs_address)
    assert code == 5
    assert "item 3 x" in one_line_error(err)


def test_signing_key_option(capsys, plan_file, tmp_path):
    key_file = tmp_path / "key.txt"
    key_file.write_text("a shared passphrase\n")
    port = free_udp_port()
    done: list[int] = []
    fake = threading.Thread(target=lambda: done.append(main([
        "fake-autopilot", "--connection", f"udpin:127.0.0.1:{port}", "--signing-key", str(key_file),
        "--duration-s", "5"])))
    fake.start()
    try:
        signed = run(capsys, "upload", str(plan_file), "--connection", f"udpout:127.0.0.1:{port}",
                     "--signing-key", str(key_file), "--timeout-s", "4")
        unsigned = run(capsys, "upload", str(plan_file), "--connection", f"udpout:127.0.0.1:{port}",
                       "--retries", "0", "--timeout-s", "4")
    finally:
        fake.join()
    assert signed[0] == 0, signed[2]
    assert unsigned[0] == 4
    assert "--signing-key" in one_line_error(unsigned[2])
    assert done == [0]


def test_fake_autopilot_command_with_injected_faults(capsys, plan_file):
    port = free_udp_port()
    done: list[int] = []
    fake = threading.Thread(target=lambda: done.append(main([
        "fake-autopilot", "--connection", f"udpin:127.0.0.1:{port}", "--autopilot", "ardupilot",
        "--max-items", "3", "--duration-s", "3"])))
    fake.start()
    try:
        code, _, err = run(capsys, "upload", str(plan_file), "--connection", f"udpout:127.0.0.1:{port}",
                           "--timeout-s", "2.5")
    finally:
        fake.join()
    assert done == [0]
    assert code == 4
    line = one_line_error(err)
    assert "MAV_MISSION_NO_SPACE" in line and "Only 3 items are supported" in line


@pytest.mark.parametrize("argv", [["--reject", "MAYBE"], ["--drop", "1.5"], ["--connection", "udpout:0.0.0.0:1"]])
def test_fake_autopilot_usage_errors(capsys, argv):
    base = {"--connection": "udpin:127.0.0.1:0"}
    base.update(dict(zip(argv[::2], argv[1::2])))
    args = ["fake-autopilot"] + [x for pair in base.items() for x in pair] + ["--duration-s", "0"]
    code, _, err = run(capsys, *args)
    assert code == 2
    one_line_error(err)


def test_progress_is_shown_only_on_a_terminal():
    class Tty(io.StringIO):
        def isatty(self) -> bool:
            return True

    tty, pipe = Tty(), io.StringIO()
    for stream in (tty, pipe):
        progress = _Progress("uploading", stream)
        progress(MissionType.MISSION, 3, 10)
        progress(MissionType.FENCE, 4, 4)
        progress.done()
    assert "uploading mission 3/10" in tty.getvalue() and "uploading fence 4/4" in tty.getvalue()
    assert pipe.getvalue() == ""


def test_console_entry_point_exit_code_without_traceback(plan_file):
    proc = subprocess.run([sys.executable, "-m", "uavgso", "upload", str(plan_file), "--connection",
                           f"udpout:127.0.0.1:{free_udp_port()}", "--timeout-s", "0.3"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 3
    assert "Traceback" not in proc.stderr and "no heartbeat" in proc.stderr


def test_a_missing_mission_file_is_exit_2_before_any_connection(capsys, tmp_path):
    """Without --autopilot too: the file is read and checked before connecting, not after a heartbeat wait."""
    started = time.monotonic()
    code, _, err = run(capsys, "upload", str(tmp_path / "nope.waypoints"), "--connection",
                       f"udpout:127.0.0.1:{free_udp_port()}", "--timeout-s", "60")
    assert code == 2 and "No such file" in one_line_error(err)
    assert time.monotonic() - started < 30  # the heartbeat timeout (60 s) was never waited for


@pytest.mark.parametrize("argv, message", [
    (["plan", "missions/map1.yaml", "--seed", "-5"], "argument --seed: must be >= 0, got -5"),
    (["plan", "missions/map1.yaml", "--population", "0"], "argument --population: must be >= 1"),
    (["upload", "m.plan", "--connection", "udpout:127.0.0.1:9", "--timeout-s", "inf"], "expected a finite number"),
    (["upload", "m.plan", "--connection", "udpout:127.0.0.1:9", "--timeout-s", "nan"], "expected a finite number"),
    (["upload", "m.plan", "--connection", "udpout:127.0.0.1:9", "--timeout-s", "-1"], "must be a number > 0"),
    (["upload", "m.plan", "--connection", "udpout:127.0.0.1:9", "--timeout-s", "soon"], "expected a number"),
    (["download", "--connection", "udpout:127.0.0.1:9", "-o", "x.plan", "--retries", "-1"], "argument --retries"),
    (["clear", "--connection", "udpout:127.0.0.1:9", "--source-system", "0"], "between 1 and 255"),
    (["fly", "missions/map1.yaml", "--connection", "udpout:127.0.0.1:9", "--link-timeout-s", "inf"],
     "argument --link-timeout-s"),
    (["fake-autopilot", "--connection", "udpin:127.0.0.1:0", "--speedup", "nan"], "argument --speedup"),
])
def test_numeric_options_are_checked_where_they_are_read(capsys, argv, message):
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == "" and "Traceback" not in err
    assert err.count("\n") == 1 and message in err


def _mavproxy_px4_file(tmp_path: Path) -> Path:
    """A PX4 mission as MAVProxy's ``wp save`` writes it: no home line, line 0 is the takeoff."""
    lines = ["QGC WPL 110"]
    for item in sample_mission(7, "px4"):
        x, y = (item.x / 1e7, item.y / 1e7) if item.frame != MavFrame.MISSION else (0.0, 0.0)
        lines.append("\t".join(str(v) for v in (item.seq, item.current, int(item.frame), int(item.command),
                                                 item.param1, item.param2, item.param3, item.param4,
                                                 f"{x:f}", f"{y:f}", item.z, item.autocontinue)))
    path = tmp_path / "saved.waypoints"
    path.write_text("\n".join(lines) + "\n")
    return path


def test_a_px4_file_saved_by_mavproxy_uploads_every_item_to_px4(capsys, tmp_path):
    with FakeAutopilot("px4") as vehicle:
        code, out, err = run(capsys, "upload", str(_mavproxy_px4_file(tmp_path)), "--connection",
                             vehicle.gcs_address)
        stored = vehicle.state.lists[MissionType.MISSION]
    assert code == 0, err
    assert "7 mission items" in out and len(stored) == 7 and stored[0].command == MavCmd.NAV_TAKEOFF


def test_a_px4_file_saved_by_mavproxy_is_refused_by_an_ardupilot_vehicle_untouched(capsys, tmp_path):
    with FakeAutopilot("ardupilot") as vehicle:
        before = repr(vehicle.state.lists)
        code, out, err = run(capsys, "upload", str(_mavproxy_px4_file(tmp_path)), "--connection",
                             vehicle.gcs_address)
        after = repr(vehicle.state.lists)
    assert code == 2 and out == ""
    assert "NAV_TAKEOFF in frame 6, not a home line" in one_line_error(err)
    assert after == before


def test_a_fence_only_plan_exports_to_a_plan_but_is_not_uploaded(capsys, tmp_path):
    fence_only = MissionPlan(mission=(), fence=sample_fence(), home=DEFAULT_HOME, autopilot="px4")
    src = write_plan(fence_only, tmp_path / "fence.plan")
    code, _, err = run(capsys, "export", str(src), "-o", str(tmp_path / "copy.plan"))
    assert code == 0, err
    assert len(read_plan(tmp_path / "copy.plan").fence) == 4
    with FakeAutopilot("px4") as vehicle:
        assert run(capsys, "upload", str(_mavproxy_px4_file(tmp_path)), "--connection", vehicle.gcs_address)[0] == 0
        before = repr(vehicle.state.lists)
        code, out, err = run(capsys, "upload", str(src), "--connection", vehicle.gcs_address)
        after = repr(vehicle.state.lists)
    assert code == 2 and "uavgso clear" in one_line_error(err) and after == before
