"""Links that are not loopback UDP: a serial line (pyserial, on two pseudo-terminals joined back to back),
a host name that does not resolve, a TCP port that refuses: each works, or fails at once in one line."""

from __future__ import annotations

import os

os.environ.setdefault("MAVLINK20", "1")

import re  # noqa: E402

import select  # noqa: E402
import socket  # noqa: E402
import threading  # noqa: E402
import time  # noqa: E402
import tty  # noqa: E402
from collections.abc import Iterator  # noqa: E402
from pathlib import Path  # noqa: E402

import pytest  # noqa: E402

from uavgso.cli.main import main  # noqa: E402
from uavgso.errors import ConnectionTimeout, LinkError  # noqa: E402
from uavgso.link.connection import Connection  # noqa: E402
from uavgso.sim.fake_autopilot import FakeAutopilot  # noqa: E402
from uavgso.sim.testing import sample_fence, sample_mission  # noqa: E402
from uavgso.link.transfer import upload_plan  # noqa: E402
from uavgso.link.verify import diff_items  # noqa: E402
from uavgso.mission.items import MissionPlan, MissionType  # noqa: E402
from uavgso.mission.planfile import read_plan  # noqa: E402
from uavgso.autopilot.profiles import profile_for  # noqa: E402
from uavgso.mission.source import load_mission_plan  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture
def null_modem() -> Iterator[tuple[str, str]]:
    """Two pseudo-terminals whose master sides a thread joins, like a null-modem cable: what a program
    writes to one device path comes out of the other. Yields the two device paths."""
    pairs = [os.openpty() for _ in range(2)]
    for _, slave in pairs:
        tty.setraw(slave)  # no echo, no line discipline: bytes as they are (pyserial sets it too)
    masters = [master for master, _ in pairs]
    stop = threading.Event()

    def bridge() -> None:
        while not stop.is_set():
            ready, _, _ = select.select(masters, [], [], 0.05)
            for fd in ready:
                try:
                    data = os.read(fd, 4096)
                except OSError:  # EIO while no program holds the other end open
                    continue
                os.write(masters[1] if fd == masters[0] else masters[0], data)

    thread = threading.Thread(target=bridge, daemon=True)
    thread.start()
    try:
        yield os.ttyname(pairs[0][1]), os.ttyname(pairs[1][1])
    finally:
        stop.set()
        thread.join()
        for master, slave in pairs:
            os.close(master)
            os.close(slave)


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_cli_uploads_over_a_serial_line(capsys, null_modem, flavour):
    vehicle_end, our_end = null_modem
    mission = str(ROOT / "missions" / "map1.yaml")
    with FakeAutopilot(flavour, address=f"serial://{vehicle_end}:57600") as vehicle:
        code = main(["upload", mission, "--connection", our_end, "--baud", "57600", "--autopilot", flavour])
        out, err = capsys.readouterr()
        stored = vehicle.state.lists
    assert code == 0, err
    assert f"on {our_end} at 57600 baud" in out and "(verified)" in out
    compiled = load_mission_plan(mission, autopilot=flavour)
    profile = profile_for(flavour)
    assert diff_items(compiled.mission, stored[MissionType.MISSION], skip_home=profile.home_item_at_seq0,
                      profile=profile) == []


def test_download_over_a_serial_url(capsys, null_modem, tmp_path):
    vehicle_end, our_end = null_modem
    plan = MissionPlan(mission=sample_mission(9), fence=sample_fence(), autopilot="px4")
    with FakeAutopilot("px4", address=f"serial://{vehicle_end}:115200") as vehicle:
        with Connection(our_end, baud=115200) as link:
            assert upload_plan(link, plan).verified
        code = main(["download", "--connection", f"serial://{our_end}:115200", "-o", str(tmp_path / "back.plan")])
        err = capsys.readouterr().err
        assert vehicle.state.lists[MissionType.FENCE]
    assert code == 0, err
    back = read_plan(tmp_path / "back.plan")
    assert diff_items(plan.mission, back.mission, profile=profile_for("px4")) == []


def test_a_serial_device_that_does_not_exist_fails_at_once(capsys, tmp_path):
    code = main(["download", "--connection", "/dev/uavgso-no-such-tty", "--baud", "57600", "-o",
                 str(tmp_path / "x.plan")])
    err = capsys.readouterr().err
    assert code == 4
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("uavgso: error: cannot open /dev/uavgso-no-such-tty at 57600 baud")


def _closed_tcp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]  # closed again when the block ends: nothing listens there


@pytest.mark.parametrize("address, error, code, phrase", [
    ("udpout:nohost.invalid:41234", LinkError, 4, "the name lookup of 'nohost.invalid' failed"),
    ("tcp:nohost.invalid:5760", LinkError, 4, "the name lookup of 'nohost.invalid' failed"),
    ("tcp:127.0.0.1:{closed}", ConnectionTimeout, 3, "Connection refused (tried for 1 s; is the vehicle serving"),
])
def test_unreachable_addresses_fail_at_once_in_one_line(capsys, tmp_path, address, error, code, phrase):
    address = address.format(closed=_closed_tcp_port())
    started = time.monotonic()
    with pytest.raises(error, match=re.escape(phrase)):
        Connection(address, heartbeat_timeout_s=10).open()
    assert time.monotonic() - started < 3.0  # not the 10 s heartbeat timeout
    assert main(["download", "--connection", address, "--timeout-s", "10", "-o", str(tmp_path / "x.plan")]) == code
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and phrase in lines[0] and "Traceback" not in lines[0]


def test_a_host_name_that_resolves_is_looked_up_once_and_works():
    with FakeAutopilot("px4") as vehicle:
        with Connection(f"udpout:localhost:{vehicle.port}", heartbeat_timeout_s=5) as link:
            assert link.autopilot == "px4" and str(link.address) == f"udpout:localhost:{vehicle.port}"
