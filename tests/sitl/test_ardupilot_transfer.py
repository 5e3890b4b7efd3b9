"""Mission transfer on a real ArduCopter (SITL, 4.8-dev): NO_SPACE right after boot, upload and verify
(mission and fence) on SERIAL0 (5760) and SERIAL1 (5762, which streams nothing unasked), the seq-0 home,
download, clear, set-current, the storage model, a real difference and a refusal, and the CLI with the
command of the original bug report. One fresh ArduCopter (EEPROM wiped) for the module.
"""

from __future__ import annotations

import math
import os
import time

os.environ.setdefault("MAVLINK20", "1")

from dataclasses import replace  # noqa: E402

import pytest  # noqa: E402

from uavgso.errors import VerificationError  # noqa: E402
from uavgso.link.connection import Connection  # noqa: E402
from uavgso.sim.testing import sample_mission  # noqa: E402
from uavgso.link.transfer import (MissionAckError, clear, download, download_plan, set_current, upload,  # noqa: E402
                                  upload_plan, verify_list)
from uavgso.link.verify import diff_items  # noqa: E402
from uavgso.mission.items import MavMissionResult, MissionItem, MissionPlan, MissionType  # noqa: E402
from uavgso.mission.planfile import read_plan, write_plan  # noqa: E402
from uavgso.autopilot.profiles import ARDUPILOT  # noqa: E402

from .conftest import HOME, skip_module_without_autopilots  # noqa: E402
from .sites import upload_the_fenced_site  # noqa: E402

pytestmark = pytest.mark.sitl
skip_module_without_autopilots()

LAT, LON = round(HOME.lat_deg * 1e7), round(HOME.lon_deg * 1e7)  # where the fixture puts the vehicle
NAN = math.nan
HOME_ITEM = MissionItem(0, 0, 16, param4=0.0, x=LAT, y=LON, z=488.0)


def connect(address: str) -> Connection:
    return Connection(address, heartbeat_timeout_s=20, autopilot="ardupilot")


def only_ignored_fields_differ(sent, back) -> bool:
    """Compared as sent, only what ArduPilot ignores differs: NAV_WAYPOINT's acceptance radius and frame 2
    of the items without a location (it reads back 0)."""
    raw = {(d.field, int(sent[d.seq].command)) for d in diff_items(sent, back, skip_home=True)}
    return raw <= {("param2", 16), ("frame", 178), ("frame", 20)}


def test_an_upload_right_after_boot_waits_out_no_space(ardupilot_sitl):
    """The fixture hands ArduPilot over as soon as it listens; an upload then meets "Only 0 items are
    supported" (MAV_MISSION_NO_SPACE) for about 2 s, which the upload waits out (-rP shows the times)."""
    with connect(ardupilot_sitl.connection) as conn:
        started = time.monotonic()
        upload(conn, sample_mission(4, "ardupilot"))
        elapsed = time.monotonic() - started
        refusals = sum("Only 0 items are supported" in text for text in conn.statustexts)
    print(f"upload right after boot: {refusals} NO_SPACE refusals, accepted after {elapsed:.2f} s")
    assert elapsed < 15.0 and (refusals == 0 or elapsed >= 0.5)


def test_map1_with_fence_on_serial0_verifies_and_reads_back_as_compiled(ardupilot_sitl, map1_plan):
    plan = map1_plan("ardupilot")
    with connect(ardupilot_sitl.connection) as conn:
        report = upload_plan(conn, plan)
        mission, fence = download(conn), download(conn, MissionType.FENCE)
        onboard = download_plan(conn)
    assert report.verified and report.count(MissionType.FENCE) == 4
    assert diff_items(plan.mission, mission, skip_home=True, profile=ARDUPILOT) == []
    assert only_ignored_fields_differ(plan.mission, mission)
    assert {item.frame for item in mission[1:]} == {0, 3}
    assert all(item.param4 == 0.0 for item in mission if item.command == 16)
    assert diff_items(plan.fence, fence, profile=ARDUPILOT) == [] and {f.frame for f in fence} == {0}
    assert (mission[0].frame, mission[0].command) == (0, 16)  # seq 0: ArduPilot's home (see the last test)
    assert onboard.mission[1:] == tuple(ARDUPILOT.native(item) for item in mission[1:])


def test_storage_model_matches_ardupilot(ardupilot_sitl):
    """What ArduCopter returns for each field, item by item, is what ARDUPILOT.stored says: plain frames,
    centimetres truncated from float32 (0.53 -> 0.52, 1.05 -> 1.04, -0.53 -> -0.52), whole-second and
    dropped params, NaN yaw -> 0 (NAV_LAND: +1), fence in frame 0 without z, rally in whole metres."""
    mission = [HOME_ITEM,
               MissionItem(1, 6, 22, 0.0, 0.0, 0.0, NAN, LAT, LON, 1.000001255013899, current=1),
               MissionItem(2, 3, 22, 3.7, 1.5, 2.5, 45.0, LAT + 1, LON + 1, 0.53),
               MissionItem(3, 6, 16, 2.7, 0.5, 1.5, NAN, LAT + 100, LON + 100, 2.07),
               MissionItem(4, 5, 16, 0.0, 2.0, 0.0, 90.0, LAT + 200, LON + 200, 500.123),
               MissionItem(5, 11, 16, 0.0, 0.0, 0.0, NAN, LAT + 300, LON + 300, 5.555),
               MissionItem(6, 2, 178, 1.0, 2.345, -2.0, 7.0, 11, 12, 13.0),
               MissionItem(7, 6, 19, 5.6, 3.3, 0.0, 0.0, LAT + 400, LON + 400, 3.0),
               MissionItem(8, 6, 16, 65535.0, 0.0, 0.0, NAN, LAT + 500, LON + 500, -0.53),
               MissionItem(9, 6, 21, 0.0, 0.0, 0.0, NAN, LAT + 600, LON + 600, 0.0),
               MissionItem(10, 6, 21, 2.5, 1.0, 0.0, -3.0, LAT + 700, LON + 700, 0.001),
               MissionItem(11, 3, 17, 0.0, 0.0, -2.5, NAN, LAT + 800, LON + 800, 4.0, autocontinue=0),
               MissionItem(12, 3, 16, 0.0, 0.0, 0.0, 0.0, LAT + 900, LON + 900, 1.05),
               MissionItem(13, 2, 20, param4=0.0)]
    fence = [MissionItem(i, 6, 5002, 3.0, 1.5, 2.5, 3.5, LAT + a, LON + b, 7.5, autocontinue=1,
                         mission_type=MissionType.FENCE)
             for i, (a, b) in enumerate([(-500, -500), (-500, 500), (500, 0)])]
    fence += [MissionItem(3, 3, 5003, 30.77, 1.0, 2.0, 3.0, LAT, LON, 5.0, mission_type=MissionType.FENCE),
              MissionItem(4, 0, 5000, 1.0, 2.0, 3.0, 4.0, LAT + 7, LON + 7, 9.0, mission_type=MissionType.FENCE)]
    rally = [MissionItem(0, 6, 5100, 1.0, 2.0, 3.0, 4.0, LAT + 1200, LON - 800, 15.77, autocontinue=1,
                         mission_type=MissionType.RALLY),
             MissionItem(1, 0, 5100, 0.0, 0.0, 0.0, 0.0, LAT + 1300, LON - 900, -3.7, mission_type=MissionType.RALLY)]
    with connect(ardupilot_sitl.connection) as conn:
        for kind, items in ((MissionType.MISSION, mission), (MissionType.FENCE, fence), (MissionType.RALLY, rally)):
            upload(conn, items, kind)
            back = download(conn, kind)
            assert diff_items(items, back, skip_home=kind == MissionType.MISSION, profile=ARDUPILOT) == [], kind
        assert download(conn)[2].z == pytest.approx(0.52, abs=1e-6)  # 0.53 m sent, 52 cm kept
        clear(conn, MissionType.ALL)


def test_unnormalised_items_verify_but_a_real_difference_fails(ardupilot_sitl):
    """Items as the old compiler made them (frame 6, NaN yaw, 10.37 m) verify; a latitude 1e-7 deg off, an
    altitude 2 cm off or another command does not."""
    items = sample_mission(5, "ardupilot")
    with connect(ardupilot_sitl.connection) as conn:
        upload(conn, items)
        verify_list(conn, items, MissionType.MISSION)
        for changed in (replace(items[2], x=items[2].x + 1), replace(items[2], z=items[2].z + 0.02),
                        replace(items[2], command=17)):
            with pytest.raises(VerificationError, match="item 2 "):
                verify_list(conn, (*items[:2], changed, *items[3:]), MissionType.MISSION)


def test_serial1_upload_set_current_download_clear_and_a_refusal(ardupilot_sitl):
    items = sample_mission(6, "ardupilot")
    with connect(ardupilot_sitl.second) as conn:
        assert upload_plan(conn, MissionPlan(mission=items, autopilot="ardupilot")).verified
        set_current(conn, 4)  # confirmed by MISSION_CURRENT(4) at once, on SERIAL1 too
        assert all(item.current == 0 for item in download(conn))  # not flying: ArduPilot marks no item current
        bad = (*items[:-1], replace(items[-1], param4=NAN))  # RTL with a NaN param4
        with pytest.raises(MissionAckError) as info:
            upload(conn, bad)
        assert info.value.result == MavMissionResult.INVALID_PARAM4
        clear(conn, MissionType.ALL)
        assert download(conn) == () and download(conn, MissionType.FENCE) == ()


def test_cli_upload_of_the_bug_report_download_and_clear_on_serial1(ardupilot_sitl, map1_plan, tmp_path, uavgso_cli):
    """``uavgso upload missions/map1.yaml --connection tcp:127.0.0.1:5762 --autopilot ardupilot``: exit 5
    before the fix ("item 1 frame: sent 6, read back 3; ..."), exit 0 and verified now."""
    compiled = map1_plan("ardupilot")
    link = ardupilot_sitl.second
    up = uavgso_cli("upload", "missions/map1.yaml", "--connection", link, "--autopilot", "ardupilot")
    assert up.returncode == 0, up.stderr
    assert up.stdout.startswith(f"uploaded {len(compiled.mission) - 1} mission items (+ home at seq 0), "
                                f"4 fence items to ardupilot system 1 on {link} in ")
    assert up.stdout.rstrip().endswith("(verified)") and up.stdout.count("\n") == 1

    out = tmp_path / "onboard.plan"
    down = uavgso_cli("download", "--connection", link, "-o", str(out))
    assert down.returncode == 0, down.stderr
    assert f"downloaded {len(compiled.mission)} mission, 4 fence and 0 rally items from ardupilot" in down.stdout
    onboard = read_plan(out)
    assert onboard.autopilot == "ardupilot"
    assert diff_items(compiled.mission, onboard.mission, skip_home=True, profile=ARDUPILOT) == []
    assert diff_items(compiled.fence, onboard.fence, profile=ARDUPILOT) == []

    # ArduPilot refuses a NaN param4 in RTL (MAV_MISSION_INVALID_PARAM4, exit 4, when it was sent): now it is
    # refused before the first byte goes out, and the vehicle keeps the mission it had
    bad = replace(compiled, mission=(*compiled.mission[:-1], replace(compiled.mission[-1], param4=NAN)))
    refused = uavgso_cli("upload", str(write_plan(bad, tmp_path / "nan-rtl.plan")), "--connection", link)
    assert refused.returncode == 2, refused.stderr
    assert refused.stderr.strip().splitlines()[-1].endswith("param4 is NaN, which MAVLink gives no meaning here")
    with connect(link) as conn:
        assert diff_items(compiled.mission, tuple(download(conn, 0)), skip_home=True, profile=ARDUPILOT) == []

    cleared = uavgso_cli("clear", "--connection", link)
    assert cleared.returncode == 0 and cleared.stdout.startswith("cleared mission, fence, rally on ardupilot system 1")
    with connect(link) as conn:
        assert [len(download(conn, kind)) for kind in (0, 1, 2)] == [0, 0, 0]


def test_seq0_reads_back_as_the_actual_home_once_there_is_one(ardupilot_sitl):
    """Whatever is uploaded at seq 0 is replaced: by zeros until ArduPilot has a position (about 20 s after
    a fresh start), then by its home (HOME_LOC, AMSL as its EKF has it). Verification skips seq 0."""
    items = sample_mission(5, "ardupilot")
    bogus = (replace(items[0], x=LAT + 5000, y=LON - 5000, z=400.0), *items[1:])
    with connect(ardupilot_sitl.connection) as conn:
        upload(conn, bogus)
        verify_list(conn, bogus, MissionType.MISSION)
        deadline = time.monotonic() + 60.0
        while (home := download(conn)[0]).x == 0 and time.monotonic() < deadline:
            assert (home.y, home.z) == (0, 0.0)
            time.sleep(1.0)
        position = conn.home_position(2.0)
    # HOME_LOC goes through ArduPilot's own conversion: 8.5455675 deg came back as 85455674 degE7 (1 cm)
    assert (home.frame, home.command) == (0, 16) and abs(home.x - LAT) <= 1 and abs(home.y - LON) <= 1, home
    assert abs(home.z - 488.0) < 1.0
    assert position is not None and abs(round(position.lat_deg * 1e7) - home.x) <= 1 and abs(position.alt_m - home.z) < 0.01


def test_a_site_with_a_plan_fence_and_a_geojson_no_fly_zone_uploads_with_its_fences(ardupilot_sitl, tmp_path,
                                                                                     uavgso_cli):
    upload_the_fenced_site(ardupilot_sitl.second, "ardupilot", tmp_path, uavgso_cli)
