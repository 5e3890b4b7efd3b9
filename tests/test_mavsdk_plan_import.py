"""Our exported ``.plan`` imported by MAVSDK 4's own QGC importer gives our mission items.

MAVSDK's ``MissionRaw.import_qgroundcontrol_mission`` needs a connected System, and what it produces
depends on that system's ``autopilot_type()``. Two fake vehicles on 127.0.0.1 (ephemeral UDP port):

* a second Mavsdk configured as an autopilot (``server_component()`` makes it send HEARTBEAT): MAVSDK
  sees it as ``Autopilot.GENERIC`` (its heartbeat says MAV_AUTOPILOT_GENERIC and the Python wrapper
  cannot change that), and the importer then adds **no** home item, even for a file whose
  firmwareType is 3;
* a pymavlink HEARTBEAT source with autopilot = MAV_AUTOPILOT_ARDUPILOTMEGA from component 1: MAVSDK
  sees ``Autopilot.ARDUPILOT`` and puts ``plannedHomePosition`` at seq 0 (frame 5, z = AMSL).

Documented differences between MAVSDK's items and ours: MAVSDK copies the file's frame unchanged
(3 where we use 6 GLOBAL_RELATIVE_ALT_INT; fence vertices 0 where we use 5 GLOBAL_INT; its home item
has frame 5 where our profile uses 0 GLOBAL). Everything else (command, current, autocontinue,
params, mission_type, x/y) must match exactly, z and params after float32 rounding.
"""

from __future__ import annotations

import os

os.environ["MAVLINK20"] = "1"  # before pymavlink is imported

import math
import socket
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from mavsdk import Autopilot, ComponentType, Configuration, ConnectionResult, Mavsdk  # noqa: E402
from mavsdk.plugins.mission_raw import MissionRaw  # noqa: E402

from uavgso.mission.compiler import compile_plan  # noqa: E402
from uavgso.mission.items import MavFrame, MissionItem, MissionPlan  # noqa: E402
from uavgso.mission.planfile import write_plan  # noqa: E402
from uavgso.autopilot.profiles import profile_for  # noqa: E402
from uavgso.mission_file import parse_mission  # noqa: E402

SPEC: dict[str, Any] = {
    "name": "mavsdk-import-test",
    "home": {"lat_deg": 47.397742, "lon_deg": 8.545594, "alt_amsl_m": 488.0},
    "bounds": {"min": [-10, -10, 0], "max": [400, 300, 50]},
    "grid": {"step_m": 1.0},
    "start": [0, 0, 2],
    "goal": [350, 250, 30],
    "vehicle": {"cruise_speed_m_s": 3.5, "max_speed_m_s": 5.0, "acceptance_radius_m": 0.75},
}
WAYPOINTS = np.array([[0.0, 0.0, 2.0], [33.3, 10.1, 12.5], [150.25, 120.75, 25.0], [350.0, 250.0, 30.0]])

# MAVSDK keeps the file's frame; these are the pairs (MAVSDK frame, our frame) we accept as equal.
EQUIVALENT_FRAMES = {(MavFrame.GLOBAL_RELATIVE_ALT, MavFrame.GLOBAL_RELATIVE_ALT_INT),
                     (MavFrame.GLOBAL, MavFrame.GLOBAL_INT),  # fence vertices
                     (MavFrame.GLOBAL_INT, MavFrame.GLOBAL)}  # ArduPilot home item


def make_plan(autopilot: str, end: str) -> MissionPlan:
    spec = parse_mission({**SPEC, "mission": {"autopilot": autopilot, "end": end, "loiter_time_s": 9.0}})
    return compile_plan(WAYPOINTS, spec)


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def same_float(a: float, b: float) -> bool:
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    return bool(np.float32(a) == np.float32(b))


def assert_mavsdk_items_match(got: list[Any], want: tuple[MissionItem, ...]) -> None:
    assert len(got) == len(want)
    for g, w in zip(got, want):
        frames = (g.frame, int(w.frame))
        assert g.frame == w.frame or frames in EQUIVALENT_FRAMES, (str(g), w)
        assert (g.seq, g.command, g.current, g.autocontinue, g.mission_type) == (
            w.seq, w.command, w.current, w.autocontinue, w.mission_type), (str(g), w)
        assert (g.x, g.y) == (w.x, w.y), (str(g), w)
        for name in ("param1", "param2", "param3", "param4", "z"):
            assert same_float(getattr(g, name), getattr(w, name)), (name, str(g), w)


@pytest.fixture
def generic_autopilot() -> Iterator[MissionRaw]:
    """MissionRaw on a GCS Mavsdk that sees a second Mavsdk (autopilot role) over loopback UDP."""
    port = free_udp_port()
    with Mavsdk(Configuration.create_with_component_type(ComponentType.AUTOPILOT)) as vehicle, \
            Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION)) as gcs:
        assert vehicle.server_component() is not None  # starts its HEARTBEAT
        assert gcs.add_any_connection(f"udpin://127.0.0.1:{port}") == ConnectionResult.SUCCESS
        assert vehicle.add_any_connection(f"udpout://127.0.0.1:{port}") == ConnectionResult.SUCCESS
        system = gcs.first_autopilot(10.0)
        assert system is not None, "MAVSDK autopilot not discovered on loopback"
        assert system.autopilot_type() == Autopilot.GENERIC
        yield MissionRaw(system)


@pytest.fixture
def ardupilot_heartbeat() -> Iterator[MissionRaw]:
    """MissionRaw on a GCS Mavsdk that hears ArduPilot-flavoured HEARTBEATs from pymavlink (sys 1, comp 1)."""
    from pymavlink import mavutil

    port = free_udp_port()
    with Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION)) as gcs:
        assert gcs.add_any_connection(f"udpin://127.0.0.1:{port}") == ConnectionResult.SUCCESS
        link = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=1, source_component=1)
        stop = threading.Event()

        def beat() -> None:
            while not stop.is_set():
                link.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_QUADROTOR,
                                        mavutil.mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0,
                                        mavutil.mavlink.MAV_STATE_STANDBY)
                stop.wait(0.2)

        thread = threading.Thread(target=beat, daemon=True)
        thread.start()
        try:
            system = gcs.first_autopilot(10.0)
            assert system is not None, "pymavlink heartbeat not seen by MAVSDK"
            assert system.autopilot_type() == Autopilot.ARDUPILOT
            yield MissionRaw(system)
        finally:
            stop.set()
            thread.join(timeout=2)
            link.close()


@pytest.mark.parametrize("end", ["rtl", "land", "loiter"])
def test_px4_plan_imports_to_the_same_items(generic_autopilot: MissionRaw, tmp_path: Path, end: str) -> None:
    plan = make_plan("px4", end)
    data = generic_autopilot.import_qgroundcontrol_mission(str(write_plan(plan, tmp_path / "px4.plan")))
    assert_mavsdk_items_match(data.mission_items, plan.mission)
    assert {item.frame for item in data.mission_items} == {MavFrame.GLOBAL_RELATIVE_ALT, MavFrame.MISSION}
    assert_mavsdk_items_match(data.geofence_items, plan.fence)
    assert data.rally_items == []


def test_generic_autopilot_gets_no_home_item_even_for_ardupilot_file(generic_autopilot: MissionRaw,
                                                                     tmp_path: Path) -> None:
    plan = make_plan("ardupilot", "rtl")
    data = generic_autopilot.import_qgroundcontrol_mission(str(write_plan(plan, tmp_path / "apm.plan")))
    # MAVSDK decides by the connected system's autopilot_type(), not by the file's firmwareType.
    assert_mavsdk_items_match(data.mission_items, profile_for("ardupilot").without_home_item(plan.mission))


@pytest.mark.parametrize("end", ["rtl", "loiter"])
def test_ardupilot_plan_imports_with_home_at_seq0(ardupilot_heartbeat: MissionRaw, tmp_path: Path, end: str) -> None:
    plan = make_plan("ardupilot", end)
    data = ardupilot_heartbeat.import_qgroundcontrol_mission(str(write_plan(plan, tmp_path / "apm.plan")))
    home = data.mission_items[0]
    assert (home.command, home.frame, home.z) == (16, MavFrame.GLOBAL_INT, 488.0)
    assert_mavsdk_items_match(data.mission_items, plan.mission)
    assert_mavsdk_items_match(data.geofence_items, plan.fence)


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_site_plan_with_its_fences_imports(generic_autopilot: MissionRaw, tmp_path: Path, autopilot: str) -> None:
    """The shipped site with a .plan fence (an inclusion polygon, an exclusion circle) and a GeoJSON no-fly
    zone (missions/sites/fenced, around the SITL home): the exported .plan holds the bounds' inclusion polygon,
    the no-fly polygons (the area outside the inclusion fence in pieces without holes) and the circle, and
    MAVSDK's importer gives exactly those fence items."""
    from uavgso.mission.items import MavCmd
    from uavgso.pipeline import run_pipeline
    from uavgso.mission_file import load_mission

    spec = load_mission(Path(__file__).resolve().parents[1] / "missions" / "sites" / "fenced" / "site.yaml")
    plan = compile_plan(run_pipeline(spec).waypoints, spec, autopilot=autopilot)
    commands = [item.command for item in plan.fence]
    assert commands.count(MavCmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION) == 4
    assert commands.count(MavCmd.NAV_FENCE_CIRCLE_EXCLUSION) == 1
    assert commands.count(MavCmd.NAV_FENCE_POLYGON_VERTEX_EXCLUSION) >= 4 + 2 * 3  # the zone, and >= 2 pieces
    data = generic_autopilot.import_qgroundcontrol_mission(str(write_plan(plan, tmp_path / "site.plan")))
    assert_mavsdk_items_match(data.geofence_items, plan.fence)
    assert_mavsdk_items_match(data.mission_items, profile_for(autopilot).without_home_item(plan.mission))
