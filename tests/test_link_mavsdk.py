"""Cross-checks with MAVSDK 4 (its C library through the ctypes binding), an independent implementation
of both ends of the mission protocol:

* MAVSDK's ``MissionRawServer`` as the vehicle and our client uploading to it (this checks the client);
* MAVSDK's ``MissionRaw`` client uploading to our fake and downloading back (this checks the fake).

MAVSDK's server heartbeat says MAV_AUTOPILOT_GENERIC, so the profile is given explicitly there.
"""

from __future__ import annotations

import os

os.environ.setdefault("MAVLINK20", "1")

import logging  # noqa: E402
import math  # noqa: E402
import threading  # noqa: E402
import time  # noqa: E402

import pytest  # noqa: E402

import mavsdk  # noqa: E402
from mavsdk import Autopilot, ComponentType, Configuration, ConnectionResult, Mavsdk  # noqa: E402
from mavsdk.plugins.mission_raw import MissionItem as SdkItem  # noqa: E402
from mavsdk.plugins.mission_raw import MissionRaw  # noqa: E402
from mavsdk.plugins.mission_raw_server import MissionRawServer, MissionRawServerResult  # noqa: E402

from uavgso.errors import UsageError  # noqa: E402
from uavgso.link.connection import Connection  # noqa: E402
from uavgso.sim.fake_autopilot import FakeAutopilot  # noqa: E402
from uavgso.sim.testing import free_udp_port, sample_fence, sample_mission  # noqa: E402
from uavgso.link.transfer import download, upload_plan  # noqa: E402
from uavgso.link.verify import diff_items  # noqa: E402
from uavgso.mission.items import MissionItem, MissionPlan, MissionType  # noqa: E402
from uavgso.autopilot.profiles import profile_for  # noqa: E402

_sdk_log = logging.getLogger("mavsdk")


@pytest.fixture(scope="module", autouse=True)
def mavsdk_logs_to_logging():
    """MAVSDK prints its log to stdout; route it into logging instead."""
    levels = {0: logging.DEBUG, 1: logging.INFO, 2: logging.WARNING, 3: logging.ERROR}
    mavsdk.log_subscribe(lambda level, message, _file, _line: _sdk_log.log(levels.get(int(level), 20), message)
                         or True)
    yield
    mavsdk.log_unsubscribe()


def to_sdk(item: MissionItem) -> SdkItem:
    return SdkItem(item.seq, int(item.frame), int(item.command), item.current, item.autocontinue, item.param1,
                   item.param2, item.param3, item.param4, item.x, item.y, item.z, int(item.mission_type))


def from_sdk(item) -> MissionItem:
    return MissionItem(seq=item.seq, frame=item.frame, command=item.command, param1=item.param1,
                       param2=item.param2, param3=item.param3, param4=item.param4, x=item.x, y=item.y, z=item.z,
                       current=item.current, autocontinue=item.autocontinue, mission_type=item.mission_type)


# ------------------------------------------------------------------------------------------- MAVSDK as vehicle

@pytest.fixture
def mavsdk_vehicle():
    """A MAVSDK autopilot (ids 1/1) with MissionRawServer, listening on a free loopback port."""
    port = free_udp_port()
    received: list[tuple[MissionRawServerResult, list[MissionItem]]] = []
    arrived = threading.Event()
    sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.AUTOPILOT))
    try:
        assert sdk.add_any_connection(f"udpin://127.0.0.1:{port}") == ConnectionResult.SUCCESS
        server = MissionRawServer(sdk.server_component())

        def on_mission(result, plan, _user_data) -> None:
            received.append((result, [from_sdk(item) for item in plan.mission_items]))
            arrived.set()

        server.subscribe_incoming_mission(on_mission)
        yield port, received, arrived
    finally:
        sdk.destroy()


def test_our_client_uploads_to_mavsdk_mission_raw_server(mavsdk_vehicle):
    port, received, arrived = mavsdk_vehicle
    mission = sample_mission(7, "px4")
    with Connection(f"udpout:127.0.0.1:{port}", autopilot="px4", heartbeat_timeout_s=5) as link:
        assert link.vehicle_heartbeat.autopilot == 0  # MAV_AUTOPILOT_GENERIC
        report = upload_plan(link, MissionPlan(mission=mission, autopilot="px4"))
        assert report.verified  # our download from MAVSDK's server matched too
        assert arrived.wait(3.0)
        deadline = time.monotonic() + 3.0
        while len(received) < 2 and time.monotonic() < deadline:
            time.sleep(0.01)
        # MAVSDK's server reports every completed upload through this one callback: our mission first,
        # then the (empty) fence that upload_plan sends to replace any old one.
        assert [len(items) for _, items in received] == [len(mission), 0]
        result, items = received[0]
        assert result == MissionRawServerResult.SUCCESS
        assert diff_items(mission, items) == []
        assert [item.current for item in items] == [item.current for item in mission]
        assert diff_items(mission, download(link)) == []


def test_mavsdk_generic_heartbeat_needs_an_explicit_profile(mavsdk_vehicle):
    port, _, _ = mavsdk_vehicle
    with pytest.raises(UsageError, match="GENERIC.*--autopilot px4"):
        Connection(f"udpout:127.0.0.1:{port}", heartbeat_timeout_s=5).open()


# ------------------------------------------------------------------------------------------- MAVSDK as GCS

@pytest.mark.parametrize("flavour, autopilot_type", [("px4", Autopilot.PX4), ("ardupilot", Autopilot.ARDUPILOT)])
def test_mavsdk_mission_raw_client_against_our_fake(flavour, autopilot_type):
    mission = sample_mission(6, flavour)
    fence = sample_fence()
    profile = profile_for(flavour)
    stored_fence = tuple(profile.stored(item) for item in fence)
    with FakeAutopilot(flavour) as vehicle:
        with Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION)) as sdk:
            assert sdk.add_any_connection(f"udpout://127.0.0.1:{vehicle.port}") == ConnectionResult.SUCCESS
            system = sdk.first_autopilot(5.0)
            assert system is not None
            deadline = time.monotonic() + 3.0
            while system.autopilot_type() != autopilot_type and time.monotonic() < deadline:
                time.sleep(0.01)
            assert system.autopilot_type() == autopilot_type
            mission_raw = MissionRaw(system)
            mission_raw.upload_mission([to_sdk(item) for item in mission])
            mission_raw.upload_geofence([to_sdk(item) for item in fence])
            stored = vehicle.state.lists
            assert diff_items(mission, stored[MissionType.MISSION], skip_home=flavour == "ardupilot",
                              profile=profile) == []
            assert stored[MissionType.FENCE] == stored_fence

            back = [from_sdk(item) for item in mission_raw.download_mission()]
            assert diff_items(mission, back, skip_home=flavour == "ardupilot", profile=profile) == []
            yaw = back[1 if flavour == "px4" else 2].param4
            if flavour == "ardupilot":
                assert back[0].frame == 0 and back[0].z == pytest.approx(vehicle.state.home.alt_m)
                assert yaw == 0.0  # ArduPilot stores a NaN yaw as 0
            else:
                assert math.isnan(yaw)
            assert [from_sdk(item) for item in mission_raw.download_geofence()] == list(stored_fence)
            mission_raw.clear_mission()
            # MAVSDK clears PX4 with MISSION_CLEAR_ALL, but ArduPilot by uploading one placeholder item at
            # seq 0, which ArduPilot (and the fake) replace with home.
            assert len(vehicle.state.lists[MissionType.MISSION]) == (1 if flavour == "ardupilot" else 0)
