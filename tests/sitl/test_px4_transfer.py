"""Mission transfer on a real PX4 (SITL, SIH quadrotor): upload and verify (mission and fence), download,
clear, set-current, PX4's legacy first request and its need for the final download ACK, the storage
model, a refusal, and the CLI. One factory-fresh PX4 for the module; each test sets up what it needs.
"""

from __future__ import annotations

import math
import os

os.environ.setdefault("MAVLINK20", "1")

from dataclasses import replace  # noqa: E402

import pytest  # noqa: E402

from uavgso.errors import VerificationError  # noqa: E402
from uavgso.link.connection import Connection  # noqa: E402
from uavgso.sim.testing import sample_mission  # noqa: E402
from uavgso.link.transfer import (clear, download, set_current, upload, upload_plan,  # noqa: E402
                                  verify_list)
from uavgso.link.verify import diff_items  # noqa: E402
from uavgso.mission.items import MavMissionResult, MissionItem, MissionType  # noqa: E402
from uavgso.mission.planfile import read_plan, write_plan  # noqa: E402
from uavgso.autopilot.profiles import PX4  # noqa: E402

from .conftest import skip_module_without_autopilots  # noqa: E402
from .sites import upload_the_fenced_site  # noqa: E402

pytestmark = pytest.mark.sitl
skip_module_without_autopilots()

LAT, LON = 473977420, 85455940
NAN = math.nan


@pytest.fixture(scope="module")
def first_requests(px4_sitl) -> list[tuple[str, int]]:
    """The requests (type, seq) PX4 answered the first upload on its GCS link with, right after start."""
    with Connection(px4_sitl.connection, heartbeat_timeout_s=20) as conn:
        with conn.subscribe("MISSION_REQUEST", "MISSION_REQUEST_INT") as sub:
            upload(conn, sample_mission(4))
            requests = []
            while (msg := sub.get(0.1)) is not None:
                requests.append((msg.get_type(), int(msg.seq)))
        return requests


@pytest.fixture
def conn(px4_sitl, first_requests):
    with Connection(px4_sitl.connection, heartbeat_timeout_s=20) as link:
        yield link


def test_first_upload_is_asked_with_a_legacy_request_then_request_int(first_requests, conn):
    assert first_requests == [("MISSION_REQUEST", 0), ("MISSION_REQUEST_INT", 1), ("MISSION_REQUEST_INT", 2),
                              ("MISSION_REQUEST_INT", 3)]
    with conn.subscribe("MISSION_REQUEST", "MISSION_REQUEST_INT") as sub:
        upload(conn, sample_mission(3))
        assert {sub.get(0.5).get_type() for _ in range(3)} == {"MISSION_REQUEST_INT"}


def test_map1_with_fence_uploads_verifies_downloads_and_clears(conn, map1_plan):
    plan = map1_plan("px4")
    report = upload_plan(conn, plan)
    assert report.verified and report.count(MissionType.FENCE) == 4
    mission, fence = download(conn), download(conn, MissionType.FENCE)
    assert diff_items(plan.mission, mission, profile=PX4) == []
    assert diff_items(plan.mission, mission) == []  # PX4 holds the compiled items as they are
    assert fence == plan.fence and mission[0].current == 1
    assert all(math.isnan(item.param4) for item in mission if item.command == 16)  # PX4 keeps a NaN yaw
    clear(conn, MissionType.ALL)
    assert download(conn) == () and download(conn, MissionType.FENCE) == ()


def test_set_current_is_confirmed_and_reads_back(conn):
    upload(conn, sample_mission(6))
    set_current(conn, 3)
    assert [item.current for item in download(conn)] == [0, 0, 0, 1, 0, 0]
    set_current(conn, 0)


def test_download_must_end_with_the_ack(conn):
    """Without the GCS's final MISSION_ACK PX4 refuses the next upload as busy (MAV_MISSION_ERROR, "Busy")
    until its 5 s protocol timeout ends the open download; ours always sends it, and an upload asks a busy
    vehicle again (every 0.5 s, for up to RetryPolicy.startup_wait_s)."""
    items = sample_mission(4)
    upload(conn, items)
    ts, tc = conn.target_system, conn.target_component
    with conn.subscribe("MISSION_COUNT", "MISSION_ITEM_INT") as sub:  # a download that leaves out the ACK
        conn.send("mission_request_list", target_system=ts, target_component=tc, mission_type=0)
        for seq in range(sub.get(2.0).count):
            conn.send("mission_request_int", target_system=ts, target_component=tc, seq=seq, mission_type=0)
            assert sub.get(2.0).seq == seq
    with conn.subscribe("MISSION_ACK") as acks:
        report = upload(conn, items)
        answers = [int(msg.type) for msg in iter(lambda: acks.get(0.01), None)]
    assert MavMissionResult.ERROR in answers and any("Busy" in text for text in report.statustexts)
    assert 1.0 < report.elapsed_s < 12.0
    conn.send("mission_ack", target_system=ts, target_component=tc, type=0, mission_type=0)
    download(conn)  # ends with the ACK ...
    assert upload(conn, items).elapsed_s < 1.0  # ... so the next upload goes through at once


def test_storage_model_matches_px4(conn):
    """What PX4 returns for each field, item by item, is what PX4.stored says (frames -> _INT ids,
    float32, NaN kept; fence items GLOBAL_INT with autocontinue 0 and param2..4 0; rally params 0)."""
    mission = [MissionItem(0, 6, 22, 0.0, 0.0, 0.0, NAN, LAT, LON, 1.000001255013899, current=1),
               MissionItem(1, 3, 16, 2.7, 0.5, 0.0, 90.0, LAT + 100, LON + 100, 2.07),
               MissionItem(2, 0, 16, 0.0, 0.0, 0.0, NAN, LAT + 200, LON, 500.123),
               MissionItem(3, 2, 178, 1.0, 2.345, -1.0, 0.0),
               MissionItem(4, 6, 21, 0.0, 1.0, 0.0, NAN, LAT + 300, LON, 0.0),
               MissionItem(5, 2, 20, param4=0.0)]
    fence = [MissionItem(i, 6, 5002, 3.0, 1.5, 2.5, 3.5, LAT + a, LON + b, 7.5, autocontinue=1,
                         mission_type=MissionType.FENCE)
             for i, (a, b) in enumerate([(-500, -500), (-500, 500), (500, 0)])]
    fence.append(MissionItem(3, 0, 5004, 12.34, 0.0, 0.0, 0.0, LAT, LON, 0.0, mission_type=MissionType.FENCE))
    rally = [MissionItem(0, 3, 5100, 1.0, 2.0, 3.0, 4.0, LAT + 1300, LON - 900, 15.77, mission_type=MissionType.RALLY)]
    for kind, items in ((MissionType.MISSION, mission), (MissionType.FENCE, fence), (MissionType.RALLY, rally)):
        upload(conn, items, kind)
        back = download(conn, kind)
        assert diff_items(items, back, profile=PX4) == [], kind
        assert all(b.frame in (2, 5, 6) for b in back)
    clear(conn, MissionType.ALL)


def test_a_real_difference_fails_verification(conn):
    items = sample_mission(5)
    upload(conn, items)
    for changed in (replace(items[1], x=items[1].x + 1), replace(items[1], z=items[1].z + 0.01),
                    replace(items[1], command=17)):
        wrong = (items[0], changed, *items[2:])
        with pytest.raises(VerificationError, match="item 1 "):
            verify_list(conn, wrong, MissionType.MISSION)


def test_cli_upload_download_clear_and_a_refusal(px4_sitl, first_requests, map1_plan, tmp_path, uavgso_cli):
    compiled = map1_plan("px4")
    n = len(compiled.mission)
    up = uavgso_cli("upload", "missions/map1.yaml", "--connection", px4_sitl.connection, "--autopilot", "px4")
    assert up.returncode == 0, up.stderr
    assert up.stdout.startswith(f"uploaded {n} mission items, 4 fence items to px4 system 1 on udpin:127.0.0.1:14550")
    assert up.stdout.rstrip().endswith("(verified)") and up.stdout.count("\n") == 1

    out = tmp_path / "onboard.plan"
    down = uavgso_cli("download", "--connection", px4_sitl.connection, "-o", str(out))
    assert down.returncode == 0, down.stderr
    assert down.stdout.strip() == f"downloaded {n} mission, 4 fence and 0 rally items from px4 system 1 to {out}"
    onboard = read_plan(out)
    assert diff_items(compiled.mission, onboard.mission, profile=PX4) == []
    assert diff_items(compiled.fence, onboard.fence, profile=PX4) == []

    # MAV_CMD_DO_SET_RELAY: MAVLink defines it (so uavgso's own checks let it through), PX4's mission does not
    # take it; a command MAVLink does not define (999) is now refused before anything is sent (exit 2)
    unsupported = MissionItem(len(compiled.mission), 2, 181, param4=0.0)
    bad = replace(compiled, mission=(*compiled.mission, unsupported))
    refused = uavgso_cli("upload", str(write_plan(bad, tmp_path / "relay.plan")), "--connection",
                         px4_sitl.connection)
    assert refused.returncode == 4
    # (PX4's STATUSTEXT "IGN MISSION_ITEM: Invalid item" reaches a just-connected GCS only sometimes.)
    assert refused.stderr.strip().splitlines()[-1].startswith(
        "uavgso: error: the vehicle refused the mission upload: MAV_MISSION_UNSUPPORTED ")

    cleared = uavgso_cli("clear", "--connection", px4_sitl.connection)
    assert cleared.returncode == 0 and cleared.stdout.startswith("cleared mission, fence, rally on px4 system 1")
    with Connection(px4_sitl.connection, heartbeat_timeout_s=20) as conn:
        assert [len(download(conn, kind)) for kind in (0, 1, 2)] == [0, 0, 0]


def test_a_site_with_a_plan_fence_and_a_geojson_no_fly_zone_uploads_with_its_fences(px4_sitl, first_requests,
                                                                                     tmp_path, uavgso_cli):
    upload_the_fenced_site(px4_sitl.connection, "px4", tmp_path, uavgso_cli)
