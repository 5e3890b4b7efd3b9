"""The mission protocol client against the fake autopilot, over real UDP/TCP on 127.0.0.1.

Both flavours: PX4 (MISSION_REQUEST_INT, seq 0 flown) and ArduPilot (legacy MISSION_REQUEST, seq 0 =
home). Faults are injected by the fake with seeded RNGs; the failure tests use a short RetryPolicy so
that they stay fast, and check that the time to fail stays within the policy's bound.
"""

from __future__ import annotations

import os

os.environ.setdefault("MAVLINK20", "1")

import math  # noqa: E402
import random  # noqa: E402
import threading  # noqa: E402
import time  # noqa: E402
from dataclasses import replace  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from uavgso.errors import ConnectionTimeout, TransferError, UsageError, VerificationError  # noqa: E402
from uavgso.autopilot import mavlink as c  # noqa: E402
from uavgso.link.address import parse_address  # noqa: E402
from uavgso.link.connection import Connection  # noqa: E402
from uavgso.link.endpoint import MavEndpoint  # noqa: E402
from uavgso.sim.fake_autopilot import FakeAutopilot  # noqa: E402
from uavgso.sim.faults import FaultConfig  # noqa: E402
from uavgso.sim.testing import free_udp_port, sample_fence, sample_mission, sample_rally  # noqa: E402
from uavgso.link.transfer import (MissionAckError, RetryPolicy, clear, download, set_current, upload,  # noqa: E402
                                  upload_plan)
from uavgso.link.verify import diff_items  # noqa: E402
from uavgso.mission.items import MavMissionResult, MissionPlan, MissionType  # noqa: E402
from uavgso.autopilot.profiles import profile_for  # noqa: E402

FAST = RetryPolicy(request_timeout_s=0.3, item_timeout_s=0.05, max_retries=2)


@pytest.fixture(params=["px4", "ardupilot"])
def flavour(request) -> str:
    return request.param


@pytest.fixture
def fake(flavour):
    with FakeAutopilot(flavour, rng=random.Random(1)) as vehicle:
        yield vehicle


@pytest.fixture
def conn(fake):
    with Connection(fake.gcs_address, heartbeat_timeout_s=5) as link:
        yield link


def plan_for(flavour: str, n: int = 6, *, fence: bool = True, rally: bool = False) -> MissionPlan:
    return MissionPlan(mission=sample_mission(n, flavour), fence=sample_fence() if fence else (),
                       rally=sample_rally() if rally else (), autopilot=flavour)


def flown(items, flavour):
    return items[1:] if flavour == "ardupilot" else items


def stored_form(items, flavour):
    """The items as the autopilot stores them (what the fake holds and a download returns)."""
    return tuple(profile_for(flavour).stored(item) for item in items)


# ------------------------------------------------------------------------------------------- connection

def test_connection_targets_the_autopilot_and_picks_its_profile(fake, conn, flavour):
    assert (conn.target_system, conn.target_component) == (1, 1)
    assert conn.autopilot == flavour
    assert conn.vehicle_heartbeat.autopilot == {"px4": 12, "ardupilot": 3}[flavour]


def test_gcs_heartbeats_are_ignored_and_a_sending_vehicle_is_found():
    """A listening uavgso (udpin, as for PX4 SITL) hears another GCS first, then the vehicle (sysid 7)."""
    port = free_udp_port()
    other_gcs = MavEndpoint(parse_address(f"udpout:127.0.0.1:{port}"), source_system=42,
                            source_component=c.MAV_COMP_ID_MISSIONPLANNER)
    other_gcs.open()
    stop = threading.Event()

    def chatter() -> None:
        while not stop.is_set():
            other_gcs.send("heartbeat", type=c.MAV_TYPE_GCS, autopilot=c.MAV_AUTOPILOT_INVALID, base_mode=0,
                           custom_mode=0, system_status=c.MAV_STATE_ACTIVE)
            stop.wait(0.05)

    thread = threading.Thread(target=chatter, daemon=True)
    thread.start()
    vehicle = FakeAutopilot("px4", address=f"udpout:127.0.0.1:{port}", system_id=7)
    try:
        timer = threading.Timer(0.3, vehicle.start)
        timer.start()
        with Connection(f"udpin:127.0.0.1:{port}", heartbeat_timeout_s=5) as link:
            assert (link.target_system, link.target_component) == (7, 1)
            upload(link, sample_mission(4))
            assert diff_items(sample_mission(4), vehicle.state.lists[MissionType.MISSION]) == []
        timer.join()
    finally:
        stop.set()
        thread.join()
        other_gcs.close()
        vehicle.stop()


def test_no_heartbeat_is_a_connection_timeout():
    started = time.monotonic()
    with pytest.raises(ConnectionTimeout, match="no heartbeat from an autopilot"):
        Connection(f"udpout:127.0.0.1:{free_udp_port()}", heartbeat_timeout_s=0.5).open()
    assert time.monotonic() - started < 2.0


def test_total_loss_from_the_start_is_a_connection_timeout():
    with FakeAutopilot("px4", faults=FaultConfig.lossy(1.0)) as vehicle:
        with pytest.raises(ConnectionTimeout):
            Connection(vehicle.gcs_address, heartbeat_timeout_s=0.5).open()


def test_we_send_heartbeats_at_1_hz():
    seen: list[float] = []
    with FakeAutopilot("px4") as fake:
        fake.add_handler("HEARTBEAT",
                         lambda msg: seen.append(time.monotonic()) if msg.get_srcSystem() == 255 else None)
        with Connection(fake.gcs_address, heartbeat_timeout_s=5):
            time.sleep(2.3)
    assert 3 <= len(seen) <= 4
    gaps = [b - a for a, b in zip(seen, seen[1:])]
    assert all(0.8 < gap < 1.3 for gap in gaps)


def test_generic_heartbeat_needs_an_explicit_autopilot():
    port = free_udp_port()
    generic = MavEndpoint(parse_address(f"udpout:127.0.0.1:{port}"), source_system=1, source_component=1)
    generic.open()
    stop = threading.Event()

    def beat() -> None:
        while not stop.is_set():
            generic.send("heartbeat", type=0, autopilot=c.MAV_AUTOPILOT_GENERIC, base_mode=0, custom_mode=0,
                         system_status=0)
            stop.wait(0.05)

    thread = threading.Thread(target=beat, daemon=True)
    thread.start()
    try:
        with pytest.raises(UsageError, match="--autopilot"):
            Connection(f"udpin:127.0.0.1:{port}", heartbeat_timeout_s=3).open()
    finally:
        stop.set()
        thread.join()
        generic.close()


# ------------------------------------------------------------------------------------------- round trips

def test_upload_plan_round_trip_with_fence_and_rally(fake, conn, flavour):
    plan = plan_for(flavour, 8, rally=True)
    progress: list[tuple[int, int, int]] = []
    report = upload_plan(conn, plan, on_progress=lambda t, done, total: progress.append((int(t), done, total)))
    assert report.verified
    assert [r.mission_type for r in report.uploads] == [MissionType.MISSION, MissionType.FENCE, MissionType.RALLY]
    assert report.count(MissionType.MISSION) == len(plan.mission)
    stored = fake.state.lists
    profile = profile_for(flavour)
    assert diff_items(flown(plan.mission, flavour), flown(stored[MissionType.MISSION], flavour), profile=profile) == []
    assert stored[MissionType.FENCE] == stored_form(plan.fence, flavour)
    assert stored[MissionType.RALLY] == stored_form(plan.rally, flavour)
    mission_progress = [p for p in progress if p[0] == MissionType.MISSION]
    assert mission_progress[-1][1:] == (len(plan.mission), len(plan.mission))
    dones = [p[1] for p in mission_progress[:len(plan.mission)]]
    assert dones == sorted(dones)

    back = download(conn, MissionType.MISSION)
    assert diff_items(plan.mission, back, skip_home=flavour == "ardupilot", profile=profile) == []
    assert back[0].current == (0 if flavour == "ardupilot" else 1)
    if flavour == "ardupilot":
        home = fake.state.home
        assert (back[0].frame, back[0].command, back[0].x, back[0].y) == (0, 16, round(home.lat_deg * 1e7),
                                                                          round(home.lon_deg * 1e7))
        assert back[0].z == pytest.approx(home.alt_m)
        assert back[1].current == 1
    assert all(item.mission_type == MissionType.MISSION for item in back)
    assert download(conn, MissionType.FENCE) == stored_form(plan.fence, flavour)


def test_nan_yaw_survives_on_px4_and_reads_back_0_on_ardupilot(conn, flavour):
    upload_plan(conn, plan_for(flavour, 5, fence=False))
    waypoints = [item for item in download(conn) if item.command == 16 and item.frame in (3, 6)]
    assert len(waypoints) == 2  # (ArduPilot's seq-0 home is in frame 0)
    if flavour == "px4":
        assert all(math.isnan(item.param4) for item in waypoints)
    else:
        assert all(item.param4 == 0.0 and item.frame == 3 for item in waypoints)


def test_tcp_link(flavour):
    with FakeAutopilot(flavour, address="tcpin:127.0.0.1:0") as vehicle:
        with Connection(vehicle.gcs_address, heartbeat_timeout_s=5) as link:
            assert upload_plan(link, plan_for(flavour)).verified


def test_upload_replaces_and_empty_upload_clears(conn, fake, flavour):
    upload_plan(conn, plan_for(flavour, 9))
    upload_plan(conn, plan_for(flavour, 4, fence=False))
    assert len(fake.state.lists[MissionType.MISSION]) == len(sample_mission(4, flavour))
    assert fake.state.lists[MissionType.FENCE] == ()
    upload(conn, (), MissionType.MISSION)
    assert fake.state.lists[MissionType.MISSION] == ()
    assert download(conn) == ()  # ArduPilot too: an empty list reads back without its home item


def test_clear_and_set_current(conn, fake, flavour):
    upload_plan(conn, plan_for(flavour, 6, rally=True))
    set_current(conn, 3)
    assert fake.state.current_seq == 3
    assert download(conn)[3].current == 1
    with pytest.raises(TransferError, match="does not exist"):
        set_current(conn, 42, policy=FAST)
    clear(conn, MissionType.FENCE)
    assert fake.state.lists[MissionType.FENCE] == ()
    assert fake.state.lists[MissionType.MISSION] != ()
    clear(conn, MissionType.ALL)
    assert all(items == () for items in fake.state.lists.values())


def test_ardupilot_refuses_clear_of_all_types_so_each_list_is_cleared():
    """ArduPilot answers MISSION_CLEAR_ALL(MAV_MISSION_TYPE_ALL) with UNSUPPORTED (4.8-dev SITL)."""
    with FakeAutopilot("ardupilot") as vehicle, Connection(vehicle.gcs_address) as link:
        upload_plan(link, plan_for("ardupilot", 5, rally=True))
        with link.subscribe("MISSION_ACK") as acks:
            link.send("mission_clear_all", target_system=1, target_component=1, mission_type=MissionType.ALL)
            assert acks.get(1.0).type == MavMissionResult.UNSUPPORTED
        assert clear(link, MissionType.ALL).mission_type == MissionType.ALL
        assert all(items == () for items in vehicle.state.lists.values())


def test_legacy_requests_are_answered_with_item_int(conn, flavour):
    """ArduPilot asks with MISSION_REQUEST (#40), PX4 with MISSION_REQUEST_INT: both get MISSION_ITEM_INT."""
    with conn.subscribe("MISSION_REQUEST", "MISSION_REQUEST_INT") as sub:
        upload(conn, sample_mission(5, flavour))
        kinds = set()
        while (msg := sub.get(0.05)) is not None:
            kinds.add(msg.get_type())
    assert kinds == {"MISSION_REQUEST" if flavour == "ardupilot" else "MISSION_REQUEST_INT"}


def test_items_must_be_numbered_in_order(conn):
    items = list(sample_mission(4))
    items[2] = replace(items[2], seq=5)
    with pytest.raises(UsageError, match="seq"):
        upload(conn, items)


def test_mission_type_of_items_follows_the_transfer(conn, fake):
    upload(conn, sample_mission(3), MissionType.RALLY)
    assert {item.mission_type for item in fake.state.lists[MissionType.RALLY]} == {MissionType.RALLY}


def test_plan_for_the_other_autopilot_is_refused(conn, flavour):
    other = "px4" if flavour == "ardupilot" else "ardupilot"
    with pytest.raises(UsageError, match=f"made for {other}"):
        upload_plan(conn, plan_for(other))


# ------------------------------------------------------------------------------------------- refusals

@pytest.mark.parametrize("result", [MavMissionResult.DENIED, MavMissionResult.UNSUPPORTED_FRAME,
                                    MavMissionResult.INVALID_PARAM5_X])
def test_refusal_names_the_result_and_quotes_the_vehicle(result, flavour):
    faults = FaultConfig(reject=result, reject_text="Mission rejected: vehicle armed")
    with FakeAutopilot(flavour, faults=faults) as vehicle, Connection(vehicle.gcs_address) as link:
        started = time.monotonic()
        with pytest.raises(MissionAckError) as info:
            upload_plan(link, plan_for(flavour))
        assert time.monotonic() - started < 1.0
    error = info.value
    assert error.exit_code == 4 and isinstance(error, TransferError)
    assert error.result == result
    message = str(error)
    assert f"MAV_MISSION_{result.name}" in message
    assert "Mission rejected: vehicle armed" in message
    assert "\n" not in message


def test_refused_fence_after_an_accepted_mission_is_still_a_failure(conn, fake):
    def count(msg) -> None:
        if msg.mission_type == MissionType.FENCE:
            fake.mission.statustext("Fence rejected: too many vertices")
            fake.send("mission_ack", target_system=msg.get_srcSystem(), target_component=msg.get_srcComponent(),
                      type=MavMissionResult.INVALID_PARAM1, mission_type=MissionType.FENCE)
        else:
            fake.mission.on_count(msg)

    fake.add_handler("MISSION_COUNT", count)
    plan = plan_for(fake.state.autopilot)
    with pytest.raises(MissionAckError) as info:
        upload_plan(conn, plan)
    assert info.value.result == MavMissionResult.INVALID_PARAM1
    assert str(info.value).startswith(f"uploaded {len(plan.mission)} mission items, but then the vehicle refused "
                                      "the fence upload: MAV_MISSION_INVALID_PARAM1")
    assert "too many vertices" in str(info.value)


def test_too_many_items_is_no_space(flavour):
    with FakeAutopilot(flavour, faults=FaultConfig(max_items=3)) as vehicle, Connection(vehicle.gcs_address) as link:
        with pytest.raises(MissionAckError) as info:
            upload(link, sample_mission(6, flavour))
        assert vehicle.state.lists[MissionType.MISSION] == ()
    assert info.value.result == MavMissionResult.NO_SPACE
    assert "MAV_MISSION_NO_SPACE" in str(info.value) and "Only 3 items are supported" in str(info.value)


def test_refused_clear(flavour):
    with FakeAutopilot(flavour, faults=FaultConfig(reject=MavMissionResult.DENIED)) as vehicle, \
            Connection(vehicle.gcs_address) as link:
        with pytest.raises(MissionAckError, match="refused the mission clear: MAV_MISSION_DENIED"):
            clear(link)


# ------------------------------------------------------------------------------------------- verification

def test_tampered_download_is_a_verification_error(flavour):
    with FakeAutopilot(flavour, faults=FaultConfig(tamper_seq=2)) as vehicle, Connection(vehicle.gcs_address) as link:
        with pytest.raises(VerificationError) as info:
            upload_plan(link, plan_for(flavour))
    assert info.value.exit_code == 5
    assert "item 2 x: sent" in str(info.value)


def test_truncated_download_is_a_verification_error(flavour):
    with FakeAutopilot(flavour, faults=FaultConfig(truncate_download=1)) as vehicle, \
            Connection(vehicle.gcs_address) as link:
        plan = plan_for(flavour, 6)
        with pytest.raises(VerificationError, match=f"{len(plan.mission)} items uploaded but "
                                                    f"{len(plan.mission) - 1} read back"):
            upload_plan(link, plan)


def test_unverified_upload_does_not_download(flavour):
    with FakeAutopilot(flavour, faults=FaultConfig(tamper_seq=2)) as vehicle, Connection(vehicle.gcs_address) as link:
        with link.subscribe("MISSION_COUNT") as sub:
            report = upload_plan(link, plan_for(flavour), verify=False)
            assert sub.get(0.2) is None  # no download was started
    assert not report.verified


def test_ardupilot_home_item_is_not_compared():
    """ArduPilot replaces seq 0 with its home, so a difference there is not a mismatch."""
    with FakeAutopilot("ardupilot", faults=FaultConfig(tamper_seq=0)) as vehicle, \
            Connection(vehicle.gcs_address) as link:
        plan = plan_for("ardupilot", fence=False)  # (a tampered fence item 0 would be caught)
        plan = replace(plan, mission=(replace(plan.mission[0], x=123, y=456, z=7.0), *plan.mission[1:]))
        assert upload_plan(link, plan).verified


# ------------------------------------------------------------------------------------------- bad links

def test_twenty_percent_loss_each_way_still_verifies(flavour):
    with FakeAutopilot(flavour, faults=FaultConfig.lossy(0.2), rng=random.Random(3)) as vehicle:
        with Connection(vehicle.gcs_address, heartbeat_timeout_s=10) as link:
            started = time.monotonic()
            report = upload_plan(link, plan_for(flavour, 8))
            elapsed = time.monotonic() - started
        assert report.verified
        assert vehicle.stats.lost_in > 0 and vehicle.stats.lost_out > 0
    assert elapsed < 30


def test_numpy_generator_drives_the_faults_too():
    faults = FaultConfig(drop_in=0.2, drop_out=0.2, duplicate=0.2, jitter_s=0.02)
    with FakeAutopilot("px4", faults=faults, rng=np.random.default_rng(5)) as vehicle:
        with Connection(vehicle.gcs_address, heartbeat_timeout_s=10) as link:
            assert upload_plan(link, plan_for("px4", 5)).verified
        assert vehicle.stats.duplicated > 0


def test_duplicates_and_reordering_are_harmless(flavour):
    faults = FaultConfig(duplicate=0.5, delay_s=0.005, jitter_s=0.03)
    with FakeAutopilot(flavour, faults=faults, rng=random.Random(2)) as vehicle:
        with Connection(vehicle.gcs_address) as link:
            assert upload_plan(link, plan_for(flavour, 10)).verified
            assert upload_plan(link, plan_for(flavour, 5)).verified
        assert vehicle.stats.duplicated > 0


def test_ardupilot_nack_of_a_repeated_item_does_not_end_the_upload():
    """Every packet of the fake doubled: ArduPilot flavour answers the second copy of each item with
    MISSION_ACK(INVALID_SEQUENCE), which for ArduPilot does not end the transfer."""
    with FakeAutopilot("ardupilot", faults=FaultConfig(duplicate=1.0)) as vehicle, \
            Connection(vehicle.gcs_address) as link:
        with link.subscribe("MISSION_ACK") as acks:
            assert upload_plan(link, plan_for("ardupilot", 6)).verified
            results = []
            while (msg := acks.get(0.05)) is not None:
                results.append(msg.type)
    assert MavMissionResult.INVALID_SEQUENCE in results


@pytest.mark.parametrize("action", ["upload", "download", "clear"])
def test_total_loss_fails_clearly_within_the_policy_bound(action):
    with FakeAutopilot("px4") as vehicle, Connection(vehicle.gcs_address) as link:
        vehicle.faults = FaultConfig.lossy(1.0)
        started = time.monotonic()
        with pytest.raises(TransferError) as info:
            if action == "upload":
                upload(link, sample_mission(5), policy=FAST)
            elif action == "download":
                download(link, policy=FAST)
            else:
                clear(link, policy=FAST)
        elapsed = time.monotonic() - started
    assert FAST.give_up_after_s - 0.05 <= elapsed <= FAST.give_up_after_s + 0.5
    assert "the vehicle did not" in str(info.value) and "gave up after" in str(info.value)


class _VanishingFake(FakeAutopilot):
    """Goes silent after receiving item ``vanish_after`` of the next upload (once that is set).

    Arming on the next MISSION_COUNT keeps a late duplicate item of an earlier upload from triggering it.
    """

    vanish_after: int | None = None
    _armed = False

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.add_handler("MISSION_COUNT", self._count)
        self.add_handler("MISSION_ITEM_INT", self._item)

    def _count(self, msg) -> None:
        self._armed = self.vanish_after is not None
        self.mission.on_count(msg)

    def _item(self, msg) -> None:
        self.mission.on_item(msg)
        if self._armed and msg.seq == self.vanish_after:
            self.faults = FaultConfig.lossy(1.0)


def test_vehicle_vanishing_mid_upload_is_never_success():
    with _VanishingFake("px4") as vehicle, Connection(vehicle.gcs_address) as link:
        upload(link, sample_mission(3))
        before = vehicle.state.lists[MissionType.MISSION]
        vehicle.vanish_after = 2
        with pytest.raises(TransferError, match=r"last asked for item 3, numbered from 0, of 7\): the upload is incomplete"):
            upload(link, sample_mission(7), policy=FAST)
        assert vehicle.state.lists[MissionType.MISSION] is before  # the old list, not a mix


class _DropsFirstAck(FakeAutopilot):
    """Loses its first MISSION_ACK (PX4 answers a repeated last item with the ACK again)."""

    dropped = False

    def send(self, name: str, **fields) -> None:
        if name == "mission_ack" and not self.dropped:
            self.dropped = True
            return
        super().send(name, **fields)


def test_lost_final_ack_is_recovered_by_repeating_the_last_item(flavour):
    """PX4 answers the repeated last item with its ACK again; ArduPilot, no longer receiving, with
    MAV_MISSION_ERROR, and then the list is read back (and found complete)."""
    with _DropsFirstAck(flavour) as vehicle, Connection(vehicle.gcs_address) as link:
        report = upload(link, sample_mission(5, flavour))
        assert vehicle.dropped and report.resends >= 1
        assert report.read_back == (flavour == "ardupilot") and report.restarts == 0
        assert report.elapsed_s < 1.0


def test_stale_accepted_ack_does_not_end_an_upload_early(conn, fake):
    """An ACCEPTED ack that arrives before all items were sent (e.g. a duplicate from a previous
    transfer) must not make a partial upload look complete."""
    original = fake.mission.on_count

    def count_then_stale_ack(msg) -> None:
        fake.send("mission_ack", target_system=msg.get_srcSystem(), target_component=msg.get_srcComponent(),
                  type=0, mission_type=msg.mission_type)
        original(msg)

    fake.add_handler("MISSION_COUNT", count_then_stale_ack)
    items = sample_mission(6, fake.state.autopilot)
    upload(conn, items)
    assert len(fake.state.lists[MissionType.MISSION]) == len(items)


def test_item_retry_policy_is_validated():
    with pytest.raises(UsageError):
        RetryPolicy(request_timeout_s=0)
    with pytest.raises(UsageError):
        RetryPolicy(startup_wait_s=-1)
    with pytest.raises(UsageError):
        RetryPolicy(max_restarts=-1)
    with pytest.raises(UsageError):
        RetryPolicy(item_budget_s=float("nan"))
    assert RetryPolicy().give_up_after_s == pytest.approx(9.0)


# ------------------------------------------------------------------------------------------- as ArduPilot stores

def test_fake_ardupilot_stores_items_as_ardupilot_does_and_verification_knows_it():
    """The items of the original bug report (frame 6, NaN yaw, z 10.37 m...) are stored the ArduPilot way
    (frame 3, yaw 0, whole centimetres, no acceptance radius); compared as sent they differ, with the
    report's message; compared in ArduPilot's stored form they verify."""
    plan = plan_for("ardupilot", 6, fence=True)
    with FakeAutopilot("ardupilot") as vehicle, Connection(vehicle.gcs_address) as link:
        assert upload_plan(link, plan).verified
        back = download(link)
    wp = back[2]
    assert (wp.frame, wp.command, wp.param2, wp.param4) == (3, 16, 0.0, 0.0)
    assert wp.z == float(np.float32(1037) / np.float32(100))  # 10.37 m, kept as 1037 cm
    assert str(diff_items(plan.mission, back, skip_home=True)[0]) == "item 1 frame: sent 6, read back 3"
    assert diff_items(plan.mission, back, skip_home=True, profile=profile_for("ardupilot")) == []
    assert vehicle.state.lists[MissionType.FENCE][0].frame == 0


def test_ardupilot_no_space_right_after_boot_is_waited_out():
    """ArduPilot answers "Only 0 items are supported" for about 2 s after boot: the upload waits it out."""
    after_s = 0.8
    with FakeAutopilot("ardupilot", faults=FaultConfig(max_items=0)) as vehicle, \
            Connection(vehicle.gcs_address) as link:
        threading.Timer(after_s, lambda: setattr(vehicle, "faults", FaultConfig())).start()
        started = time.monotonic()
        report = upload(link, sample_mission(5, "ardupilot"))
        elapsed = time.monotonic() - started
    assert report.count == 6
    assert after_s <= elapsed < after_s + 1.5


def test_ardupilot_no_space_that_persists_fails_within_the_bound_and_says_why():
    policy = replace(FAST, startup_wait_s=1.0)
    with FakeAutopilot("ardupilot", faults=FaultConfig(max_items=0)) as vehicle, \
            Connection(vehicle.gcs_address) as link:
        started = time.monotonic()
        with pytest.raises(MissionAckError) as info:
            upload(link, sample_mission(5, "ardupilot"), policy=policy)
        elapsed = time.monotonic() - started
    assert 1.0 - 0.6 <= elapsed <= 1.0 + 1.0
    message = str(info.value)
    assert info.value.exit_code == 4 and info.value.result == MavMissionResult.NO_SPACE and "\n" not in message
    assert "Only 0 items are supported" in message and "still not ready after 1 s" in message


@pytest.mark.parametrize("flavour, max_items", [("px4", 0), ("ardupilot", 3)])
def test_other_no_space_is_not_retried(flavour, max_items):
    with FakeAutopilot(flavour, faults=FaultConfig(max_items=max_items)) as vehicle, \
            Connection(vehicle.gcs_address) as link:
        started = time.monotonic()
        with pytest.raises(MissionAckError, match="NO_SPACE"):
            upload(link, sample_mission(6, flavour))
        assert time.monotonic() - started < 0.5
