"""Mission transfers on lossy links: through a lossy loopback UDP proxy (an independent relay thread between
our link and the vehicle, dropping datagrams each way with a seeded generator) against the fake autopilot
and MAVSDK's own MissionRawServer; and, with scripted vehicles, each recovery on its own: a vehicle that
abandons an upload and starts over, a lost final ACK settled by reading the list back, a busy vehicle, a
download whose vehicle falls silent, the bounds, and what the vehicle holds when a plan upload fails.

The lossy runs are few (the statistics are in benchmarks/bench_upload.py); they assert outcomes, never
exact packet counts, since which packet meets which loss decision depends on thread timing.
"""

from __future__ import annotations

import os

os.environ.setdefault("MAVLINK20", "1")

import socket  # noqa: E402
import threading  # noqa: E402
import time  # noqa: E402
from dataclasses import replace  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from uavgso.cli.main import main  # noqa: E402
from uavgso.errors import TransferError, UsageError, VerificationError  # noqa: E402
from uavgso.link.connection import Connection  # noqa: E402
from uavgso.sim.fake_autopilot import FakeAutopilot  # noqa: E402
from uavgso.sim.faults import FaultConfig  # noqa: E402
from uavgso.sim.lossy_proxy import LossyUdpProxy  # noqa: E402
from uavgso.sim.testing import free_udp_port, sample_fence, sample_mission  # noqa: E402
from uavgso.link.transfer import (MissionAckError, RetryPolicy, download, upload, upload_plan)  # noqa: E402
from uavgso.link.verify import diff_items  # noqa: E402
from uavgso.mission.items import MavMissionResult, MissionPlan, MissionType  # noqa: E402
from uavgso.mission.planfile import read_plan  # noqa: E402
from uavgso.autopilot.profiles import profile_for  # noqa: E402
from uavgso.mission.source import load_mission_plan  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
MISSION, FENCE = MissionType.MISSION, MissionType.FENCE


def plan_for(flavour: str, n: int = 7) -> MissionPlan:
    return MissionPlan(mission=sample_mission(n, flavour), fence=sample_fence(), autopilot=flavour)


def holds_plan(vehicle: FakeAutopilot, plan: MissionPlan) -> bool:
    profile = profile_for(plan.autopilot)
    stored = vehicle.state.lists
    return (diff_items(plan.mission, stored[MISSION], skip_home=profile.home_item_at_seq0, profile=profile) == []
            and diff_items(plan.fence, stored[FENCE], profile=profile) == [])


# ------------------------------------------------------------------------------------------- the proxy

def _relay(loss_up: float, loss_down: float, seed: int, n: int = 300) -> tuple[list[int], LossyUdpProxy]:
    """Send n numbered datagrams through a proxy to an echoing socket; the numbers that came back."""
    echo = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    echo.bind(("127.0.0.1", 0))
    echo.settimeout(0.05)
    client = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    client.bind(("127.0.0.1", 0))
    client.settimeout(0.05)
    stop = threading.Event()
    back: list[int] = []

    def echo_loop() -> None:
        while not stop.is_set():
            try:
                data, source = echo.recvfrom(100)
            except socket.timeout:
                continue
            echo.sendto(data, source)

    def collect() -> None:  # as they come: a socket queues only a few hundred datagrams
        while not stop.is_set():
            try:
                back.append(int.from_bytes(client.recvfrom(100)[0], "big"))
            except socket.timeout:
                continue

    threads = [threading.Thread(target=job, daemon=True) for job in (echo_loop, collect)]
    for thread in threads:
        thread.start()
    with LossyUdpProxy(echo.getsockname()[1], loss_up=loss_up, loss_down=loss_down,
                       rng=np.random.default_rng(seed)) as proxy:
        for i in range(n):
            client.sendto(i.to_bytes(2, "big"), ("127.0.0.1", proxy.port))
            time.sleep(0.0005)  # keep the order of the datagrams, and so of the decisions, fixed
        deadline = time.monotonic() + 5.0
        stats = proxy.stats
        while time.monotonic() < deadline and (stats.up_forwarded + stats.up_lost < n
                                               or stats.down_forwarded + stats.down_lost < stats.up_forwarded
                                               or len(back) < stats.down_forwarded):
            time.sleep(0.01)
    stop.set()
    for thread in threads:
        thread.join()
    echo.close()
    client.close()
    return back, proxy


def test_proxy_loses_the_given_fraction_each_way_as_its_seed_decides():
    up_only, proxy = _relay(0.3, 0.0, seed=4)
    assert proxy.stats.up_lost + proxy.stats.up_forwarded == 300 and proxy.stats.down_lost == 0
    assert 0.2 < proxy.stats.up_lost / 300 < 0.4 and len(up_only) == proxy.stats.up_forwarded
    assert _relay(0.3, 0.0, seed=4)[0] == up_only  # the same seed loses the same datagrams
    assert _relay(0.3, 0.0, seed=5)[0] != up_only
    down_only, proxy = _relay(0.0, 0.5, seed=4)
    assert proxy.stats.up_lost == 0 and 0.4 < proxy.stats.down_lost / 300 < 0.6
    assert len(_relay(0.0, 0.0, seed=0)[0]) == 300
    with pytest.raises(UsageError):
        LossyUdpProxy(1234, loss_up=1.5, loss_down=0.0, rng=np.random.default_rng(0))


# ------------------------------------------------------------------------------------------- through the proxy

@pytest.mark.parametrize("flavour, seed", [("px4", 1), ("ardupilot", 2)])
def test_cli_uploads_and_downloads_map1_through_30_percent_loss_each_way(capsys, tmp_path, flavour, seed):
    mission = str(ROOT / "missions" / "map1.yaml")
    compiled = load_mission_plan(mission, autopilot=flavour)
    with FakeAutopilot(flavour) as vehicle:
        with LossyUdpProxy(vehicle.port, loss_up=0.3, loss_down=0.3, rng=np.random.default_rng(seed)) as proxy:
            code = main(["upload", mission, "--connection", proxy.gcs_address, "--autopilot", flavour])
            out, err = capsys.readouterr()
            assert code == 0, err
            assert "(verified)" in out and holds_plan(vehicle, compiled)
            code = main(["download", "--connection", proxy.gcs_address, "-o", str(tmp_path / "back.plan")])
            assert code == 0, capsys.readouterr().err
        assert proxy.stats.up_lost > 0 and proxy.stats.down_lost > 0
    back = read_plan(tmp_path / "back.plan")
    profile = profile_for(flavour)
    assert diff_items(compiled.mission, back.mission, skip_home=profile.home_item_at_seq0, profile=profile) == []
    assert diff_items(compiled.fence, back.fence, profile=profile) == []


@pytest.fixture
def mavsdk_vehicle():
    """MAVSDK 4's MissionRawServer as the vehicle (ids 1/1) on a free loopback port; every completed
    upload it reports is collected as (result name, items)."""
    import mavsdk
    from mavsdk import ComponentType, Configuration, ConnectionResult, Mavsdk
    from mavsdk.plugins.mission_raw_server import MissionRawServer

    mavsdk.log_subscribe(lambda *_args: True)  # it logs every Busy and timeout
    port = free_udp_port()
    received: list[tuple[str, list[int]]] = []
    sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.AUTOPILOT))
    try:
        assert sdk.add_any_connection(f"udpin://127.0.0.1:{port}") == ConnectionResult.SUCCESS
        server = MissionRawServer(sdk.server_component())
        server.subscribe_incoming_mission(
            lambda result, plan, _ud: received.append((result.name, [i.command for i in plan.mission_items])))
        yield port, received
    finally:
        sdk.destroy()
        mavsdk.log_unsubscribe()


def test_upload_to_mavsdk_mission_raw_server_through_30_percent_loss(mavsdk_vehicle):
    port, received = mavsdk_vehicle
    plan = plan_for("px4")
    with LossyUdpProxy(port, loss_up=0.3, loss_down=0.3, rng=np.random.default_rng(3)) as proxy:
        with Connection(proxy.gcs_address, autopilot="px4", heartbeat_timeout_s=10) as link:
            report = upload_plan(link, plan)
            back = download(link, MISSION)
    assert report.verified
    assert diff_items(plan.mission, back, profile=profile_for("px4")) == []
    completed = [commands for result, commands in received if result == "SUCCESS"]
    assert [int(i.command) for i in plan.mission] in completed
    assert completed[-1] == [int(i.command) for i in plan.fence]  # the fence, after the mission


def test_mavsdk_abandons_an_upload_and_starts_over_on_our_mission_count(mavsdk_vehicle):
    """All our messages lost for 3 s after item 3: MAVSDK's server gives up (5 requests 0.5 s apart);
    we send MISSION_COUNT again when it falls silent, and it starts over."""
    port, received = mavsdk_vehicle
    items = sample_mission(8, "px4")
    with LossyUdpProxy(port, loss_up=0.0, loss_down=0.0, rng=np.random.default_rng(0)) as proxy:
        def cut_after_item_3(_kind, done: int, _total: int) -> None:
            if done == 4 and proxy.loss_up == 0.0 and not cut.is_set():
                cut.set()
                proxy.loss_up = 1.0
                threading.Timer(3.0, lambda: setattr(proxy, "loss_up", 0.0)).start()

        cut = threading.Event()
        with Connection(proxy.gcs_address, autopilot="px4", heartbeat_timeout_s=10) as link:
            report = upload(link, items, on_progress=cut_after_item_3)
    assert cut.is_set() and report.restarts == 1
    commands = [int(i.command) for i in items]
    # its own account of giving up: with the items it had when the cut began (the 4th may have been on its way)
    gave_up = [got for kind, got in received if kind == "TIMEOUT"]
    assert gave_up and all(got in (commands[:3], commands[:4]) for got in gave_up), received
    assert received[-1] == ("SUCCESS", commands)


# ------------------------------------------------------------------------------------------- scripted vehicles

class _Scripted(FakeAutopilot):
    """A fake whose MISSION_ACKs (of ``ack_type``) and items can be intercepted by a test."""

    def __init__(self, *args, drop_acks: int = 0, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.drop_acks = drop_acks  # how many MISSION_ACK(ACCEPTED) of mission uploads to lose
        self.lists_received: list[int] = []

    def send(self, name: str, **fields) -> None:
        if (name == "mission_ack" and fields["type"] == MavMissionResult.ACCEPTED and fields["mission_type"] == 0
                and self.drop_acks > 0):
            self.drop_acks -= 1
            return
        super().send(name, **fields)


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_lost_final_ack_is_settled_by_reading_the_list_back(flavour):
    """PX4 answers the repeated last item with its ACK again (lost too, here), ArduPilot with ERROR (no
    longer receiving): either way the read-back shows the vehicle holds the list, so the upload succeeded."""
    plan = plan_for(flavour)
    with _Scripted(flavour, drop_acks=100) as vehicle, Connection(vehicle.gcs_address) as link:
        report = upload_plan(link, plan)
        assert holds_plan(vehicle, plan)
    assert report.verified
    mission = report.uploads[0]
    assert mission.read_back and mission.restarts == 0
    assert not report.uploads[1].read_back
    assert mission.elapsed_s < RetryPolicy().request_timeout_s + 1.5


class _ForgetsTheLastItem(FakeAutopilot):
    """Once armed, gives up the upload silently at its last item (it keeps the old list, sends no ACK)."""

    armed = forgot = False

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.add_handler("MISSION_ITEM_INT", self._item)

    def _item(self, msg) -> None:
        upload_ = self.mission._upload
        if self.armed and not self.forgot and upload_ is not None and msg.seq == upload_.count - 1:
            self.forgot = True
            self.mission._upload = None
            return
        self.mission.on_item(msg)


def test_a_read_back_that_differs_restarts_the_upload():
    with _ForgetsTheLastItem("px4") as vehicle, Connection(vehicle.gcs_address) as link:
        upload(link, sample_mission(3))
        vehicle.armed = True
        report = upload(link, sample_mission(6))
        assert vehicle.forgot and report.restarts == 1 and not report.read_back
        assert diff_items(sample_mission(6), vehicle.state.lists[MISSION]) == []


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_a_vehicle_that_gave_up_starts_over_on_our_mission_count(flavour):
    """Our messages lost for 1 s after item 2; the vehicle gives up after 0.5 s (PX4 flavour silently with
    "Operation timeout", ArduPilot flavour with OPERATION_CANCELLED, which is lost here too)."""
    items = sample_mission(7, flavour)
    once = threading.Event()

    def cut(_kind, done: int, _total: int) -> None:
        if done == 3 and not once.is_set():
            once.set()
            vehicle.faults = FaultConfig(drop_in=1.0, drop_out=1.0)
            threading.Timer(1.0, lambda: setattr(vehicle, "faults", FaultConfig())).start()

    with FakeAutopilot(flavour, give_up_s=0.5) as vehicle, Connection(vehicle.gcs_address) as link:
        report = upload(link, items, on_progress=cut)
        assert report.restarts == 1
        assert diff_items(items, vehicle.state.lists[MISSION], skip_home=flavour == "ardupilot",
                          profile=profile_for(flavour)) == []


def test_operation_cancelled_restarts_at_once():
    """ArduPilot's own give-up, MISSION_ACK(OPERATION_CANCELLED), arrives: the upload starts over."""
    items = sample_mission(6, "ardupilot")

    once = threading.Event()

    def deaf(_kind, done: int, _total: int) -> None:
        if done == 2 and not once.is_set():
            once.set()
            vehicle.faults = FaultConfig(drop_in=1.0)  # it hears nothing, but we hear it
            threading.Timer(0.6, lambda: setattr(vehicle, "faults", FaultConfig())).start()

    with FakeAutopilot("ardupilot", give_up_s=0.4) as vehicle, Connection(vehicle.gcs_address) as link:
        with link.subscribe("MISSION_ACK") as acks:
            report = upload(link, items, on_progress=deaf)
            results = [int(m.type) for m in iter(lambda: acks.get(0.01), None)]
    assert MavMissionResult.OPERATION_CANCELLED in results and report.restarts == 1
    assert report.elapsed_s < RetryPolicy().request_timeout_s + 1.0  # at once, not after a silent spell


def test_restarts_are_bounded():
    """A vehicle that cancels every attempt at item 2: max_restarts + 1 attempts, then a clear failure."""
    policy = RetryPolicy(max_restarts=2)

    class Cancels(FakeAutopilot):
        def __init__(self, *args, **kwargs) -> None:
            super().__init__(*args, **kwargs)
            self.add_handler("MISSION_ITEM_INT", self._item)
            self.attempts = 0

        def _item(self, msg) -> None:
            if msg.seq == 2 and self.mission._upload is not None:
                self.attempts += 1
                self.mission._upload = None
                self.send("mission_ack", target_system=msg.get_srcSystem(), target_component=msg.get_srcComponent(),
                          type=MavMissionResult.OPERATION_CANCELLED, mission_type=0)
                return
            self.mission.on_item(msg)

    with Cancels("ardupilot") as vehicle, Connection(vehicle.gcs_address) as link:
        before = vehicle.state.lists[MISSION]
        with pytest.raises(TransferError, match="did not complete the mission upload of 6 items in 3 attempts") as info:
            upload(link, sample_mission(5, "ardupilot"), policy=policy)
        assert vehicle.attempts == 3 and vehicle.state.lists[MISSION] is before
    assert info.value.exit_code == 4 and "\n" not in str(info.value)


def test_the_time_budget_bounds_a_slow_vehicle():
    policy = RetryPolicy(request_timeout_s=0.3, item_timeout_s=0.25, max_retries=2, max_restarts=0,
                         item_budget_s=0.01)
    assert policy.budget_s(30) == pytest.approx(0.9 + 0.3)
    assert RetryPolicy().budget_s(300) == pytest.approx(9.0 * 5 + 300)
    with FakeAutopilot("px4", faults=FaultConfig(delay_s=0.05)) as vehicle, Connection(vehicle.gcs_address) as link:
        started = time.monotonic()
        with pytest.raises(TransferError, match="did not finish within its time budget of 1 s"):
            upload(link, sample_mission(30), policy=policy)
    assert time.monotonic() - started < 1.2 + 0.5


class _BusyAtFirst(FakeAutopilot):
    """Answers MISSION_COUNT with MAV_MISSION_ERROR (PX4: another transfer still open) for ``busy_s``."""

    def __init__(self, *args, busy_s: float, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.busy_until = time.monotonic() + busy_s
        self.add_handler("MISSION_COUNT", self._count)

    def _count(self, msg) -> None:
        if time.monotonic() < self.busy_until:
            self.mission.statustext("WPM: IGN MISSION_COUNT: Busy")
            self.send("mission_ack", target_system=msg.get_srcSystem(), target_component=msg.get_srcComponent(),
                      type=MavMissionResult.ERROR, mission_type=msg.mission_type)
        else:
            self.mission.on_count(msg)


def test_a_busy_vehicle_is_asked_again():
    with _BusyAtFirst("px4", busy_s=1.0) as vehicle, Connection(vehicle.gcs_address) as link:
        report = upload(link, sample_mission(5))
        assert diff_items(sample_mission(5), vehicle.state.lists[MISSION]) == []
    assert report.elapsed_s >= 0.9


def test_a_vehicle_busy_for_longer_than_startup_wait_fails_saying_so():
    policy = RetryPolicy(startup_wait_s=1.0)
    with _BusyAtFirst("px4", busy_s=60) as vehicle, Connection(vehicle.gcs_address) as link:
        started = time.monotonic()
        with pytest.raises(MissionAckError) as info:
            upload(link, sample_mission(5), policy=policy)
    assert 1.0 <= time.monotonic() - started < 2.0
    assert info.value.result == MavMissionResult.ERROR
    assert "still busy after 1 s of retries" in str(info.value) and "IGN MISSION_COUNT: Busy" in str(info.value)


def test_a_download_whose_vehicle_falls_silent_starts_over():
    policy = RetryPolicy(request_timeout_s=0.4, max_retries=5)
    requests: list[float] = []
    items = sample_mission(12)
    with FakeAutopilot("px4") as vehicle, Connection(vehicle.gcs_address) as link:
        upload(link, items)
        original = vehicle.mission.on_request_list
        vehicle.add_handler("MISSION_REQUEST_LIST", lambda msg: (requests.append(time.monotonic()), original(msg)))

        once = threading.Event()

        def mute(_kind, done: int, _total: int) -> None:
            if done == 4 and not once.is_set():
                once.set()
                vehicle.faults = FaultConfig(drop_out=1.0)
                threading.Timer(1.2, lambda: setattr(vehicle, "faults", FaultConfig())).start()

        back = download(link, MISSION, policy=policy, on_progress=mute)
    assert diff_items(items, back) == []
    assert len(requests) >= 2  # MISSION_REQUEST_LIST again after 2 x 0.4 s of silence


# ------------------------------------------------------------------------------------------- what the vehicle holds

def test_mission_new_fence_refused_says_exactly_what_the_vehicle_holds():
    with FakeAutopilot("px4") as vehicle, Connection(vehicle.gcs_address) as link:
        def count(msg) -> None:
            if msg.mission_type == FENCE:
                vehicle.send("mission_ack", target_system=msg.get_srcSystem(), target_component=msg.get_srcComponent(),
                             type=MavMissionResult.INVALID_PARAM1, mission_type=FENCE)
            else:
                vehicle.mission.on_count(msg)

        vehicle.add_handler("MISSION_COUNT", count)
        with pytest.raises(MissionAckError) as info:
            upload_plan(link, plan_for("px4"))
    assert info.value.vehicle_holds == {MISSION: "new", FENCE: "old"}
    assert str(info.value).endswith("; the vehicle now holds the new mission (acknowledged) and its old fence: "
                                    "upload again (or clear) before flying")


def test_refused_first_list_leaves_the_old_lists():
    with FakeAutopilot("px4", faults=FaultConfig(reject=MavMissionResult.DENIED)) as vehicle, \
            Connection(vehicle.gcs_address) as link:
        with pytest.raises(MissionAckError) as info:
            upload_plan(link, plan_for("px4"))
    assert info.value.vehicle_holds == {MISSION: "old", FENCE: "old"}
    assert str(info.value).startswith("the vehicle refused the mission upload: MAV_MISSION_DENIED")
    assert str(info.value).endswith("; the vehicle still holds its old mission and its old fence")


def test_ardupilot_mission_refused_midway_may_be_partly_overwritten():
    """ArduPilot writes mission items as they arrive, so an upload refused at item 3 leaves a mix."""
    with FakeAutopilot("ardupilot") as vehicle, Connection(vehicle.gcs_address) as link:
        def item(msg) -> None:
            if msg.seq == 3 and msg.mission_type == MISSION:
                vehicle.mission._upload = None
                vehicle.send("mission_ack", target_system=msg.get_srcSystem(), target_component=msg.get_srcComponent(),
                             type=MavMissionResult.INVALID_PARAM7, mission_type=MISSION)
            else:
                vehicle.mission.on_item(msg)

        vehicle.add_handler("MISSION_ITEM_INT", item)
        with pytest.raises(MissionAckError, match="MAV_MISSION_INVALID_PARAM7") as info:
            upload_plan(link, plan_for("ardupilot"))
    assert info.value.vehicle_holds == {MISSION: "mixed", FENCE: "old"}
    assert "a mission that may be partly overwritten and its old fence" in str(info.value)


def test_a_read_back_that_differs_names_the_list():
    with FakeAutopilot("px4", faults=FaultConfig(tamper_seq=2)) as vehicle, Connection(vehicle.gcs_address) as link:
        plan = replace(plan_for("px4"), fence=sample_fence()[:2])  # (fence items 0 and 1 only: not tampered)
        with pytest.raises(VerificationError) as info:
            upload_plan(link, plan)
    assert info.value.exit_code == 5
    assert info.value.vehicle_holds == {MISSION: "differs", FENCE: "new"}
    assert "a mission that differs from the plan and the new fence (acknowledged)" in str(info.value)
