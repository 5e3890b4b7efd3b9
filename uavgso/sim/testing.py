"""Small helpers shared by the link tests and the upload benchmark: hand-built missions, free ports.

The missions are built here by hand (not by the compiler) so that link tests do not depend on it.
"""

from __future__ import annotations

import math
import socket
from dataclasses import replace

from ..mission.items import GeoPoint, MavCmd, MavFrame, MissionItem, MissionType
from .vehicle_state import DEFAULT_HOME


def sample_mission(n_items: int, autopilot: str = "px4", home: GeoPoint = DEFAULT_HOME) -> tuple[MissionItem, ...]:
    """``n_items`` flown items: NAV_TAKEOFF, NAV_WAYPOINTs (frame 6, degE7 x/y, NaN yaw), a DO_CHANGE_SPEED
    among them, and RTL; for ArduPilot a home item is put in front (so the list is one longer)."""
    if n_items < 2:
        raise ValueError("a sample mission needs at least a takeoff and an RTL")
    lat0, lon0 = round(home.lat_deg * 1e7), round(home.lon_deg * 1e7)
    flown = [MissionItem(seq=0, frame=MavFrame.GLOBAL_RELATIVE_ALT_INT, command=MavCmd.NAV_TAKEOFF,
                         x=lat0, y=lon0, z=10.0, current=1)]
    for i in range(1, n_items - 1):
        if i == 2:
            flown.append(MissionItem(seq=i, frame=MavFrame.MISSION, command=MavCmd.DO_CHANGE_SPEED,
                                     param1=1.0, param2=5.0, param3=-1.0, param4=0.0))
            continue
        flown.append(MissionItem(seq=i, frame=MavFrame.GLOBAL_RELATIVE_ALT_INT, command=MavCmd.NAV_WAYPOINT,
                                 param1=0.0, param2=2.0, param3=0.0, param4=math.nan,
                                 x=lat0 + 937 * i, y=lon0 + 411 * (i % 7), z=10.0 + 0.37 * i))
    flown.append(MissionItem(seq=n_items - 1, frame=MavFrame.MISSION, command=MavCmd.NAV_RETURN_TO_LAUNCH,
                             param4=0.0))
    if autopilot != "ardupilot":
        return tuple(flown)
    home_item = MissionItem(seq=0, frame=MavFrame.GLOBAL, command=MavCmd.NAV_WAYPOINT, param4=0.0,
                            x=lat0, y=lon0, z=float(home.alt_m))
    return (home_item, *(replace(item, seq=item.seq + 1) for item in flown))


def sample_fence(home: GeoPoint = DEFAULT_HOME) -> tuple[MissionItem, ...]:
    """A 4-vertex inclusion polygon around home (fence items as QGC and MAVSDK make them: autocontinue 0)."""
    lat0, lon0 = round(home.lat_deg * 1e7), round(home.lon_deg * 1e7)
    corners = [(-1, -1), (-1, 1), (1, 1), (1, -1)]
    return tuple(MissionItem(seq=i, frame=MavFrame.GLOBAL_INT, command=MavCmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                             param1=4.0, param4=0.0, x=lat0 + 5000 * a, y=lon0 + 7000 * b, autocontinue=0,
                             mission_type=MissionType.FENCE) for i, (a, b) in enumerate(corners))


def sample_rally(home: GeoPoint = DEFAULT_HOME) -> tuple[MissionItem, ...]:
    """One rally point near home."""
    lat0, lon0 = round(home.lat_deg * 1e7), round(home.lon_deg * 1e7)
    return (MissionItem(seq=0, frame=MavFrame.GLOBAL_RELATIVE_ALT_INT, command=MavCmd.NAV_RALLY_POINT,
                        param4=0.0, x=lat0 + 1200, y=lon0 - 800, z=15.0, mission_type=MissionType.RALLY),)


def free_udp_port(host: str = "127.0.0.1") -> int:
    """A UDP port that was free a moment ago (bind port 0, read it, close): for peers that must be told
    their port in advance, such as MAVSDK's ``udpin://``."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind((host, 0))
        return sock.getsockname()[1]
