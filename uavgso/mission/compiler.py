"""Planned ENU waypoints -> a MAVLink mission (and geofence) for PX4 or ArduPilot.

The mission flies: NAV_TAKEOFF above the start, DO_CHANGE_SPEED to the cruise speed, one NAV_WAYPOINT
per planned waypoint (start and goal included), then the end the mission file asks for (RTL, LAND or
a loiter at the goal). Positional items have their altitude above home (the planner's z) and lat/lon as
degE7 integers; items without a position use MAV_FRAME_MISSION. Every item is then put in the
autopilot's native form (``AutopilotProfile.native``): for PX4 frame GLOBAL_RELATIVE_ALT_INT; for
ArduPilot frame GLOBAL_RELATIVE_ALT, the altitude on its centimetre grid and yaw 0 for NaN, which is
how ArduPilot stores them. The ArduPilot profile puts its home item at seq 0 in front. ArduCopter keeps
no per-waypoint acceptance radius (it uses ``WPNAV_RADIUS``): param2 still carries the mission's
radius, and ``metadata["acceptance_radius_param"]`` names the parameter to set instead.

The geofence is the map's x/y rectangle as one inclusion polygon (frame GLOBAL_INT for PX4, GLOBAL for
ArduPilot, as each stores it). Fence items carry no altitude: the ceiling (bounds z max) is recorded in
``MissionPlan.metadata["fence_alt_max_m"]`` and must be set as a parameter on the vehicle (PX4
``GF_MAX_VER_DIST``, ArduPilot ``FENCE_ALT_MAX``).
"""

from __future__ import annotations

import logging
import math
from dataclasses import replace

import numpy as np
from numpy.typing import ArrayLike

from ..errors import UsageError
from ..geo import enu_to_geodetic
from ..spec import MissionSpec
from .items import GeoPoint, MavCmd, MavFrame, MissionItem, MissionPlan, MissionType
from .profiles import AutopilotProfile, profile_for, renumber

log = logging.getLogger(__name__)

#: NAV_TAKEOFF never targets less than this (metres above home): a lower takeoff is not a takeoff.
MIN_TAKEOFF_ALT_M = 1.0

#: MAV_CMD_DO_CHANGE_SPEED param1 value for groundspeed (MAVLink SPEED_TYPE_GROUNDSPEED).
SPEED_TYPE_GROUNDSPEED = 1.0


def _profile(spec: MissionSpec, autopilot: str | None) -> AutopilotProfile:
    return profile_for(autopilot if autopilot is not None else spec.mission.autopilot)


def _checked_waypoints(waypoints_enu: ArrayLike) -> np.ndarray:
    """The waypoints as a finite float64 (K, 3) array with K >= 1, or UsageError saying what is wrong."""
    try:
        wps = np.asarray(waypoints_enu, dtype=np.float64)
    except (TypeError, ValueError):
        raise UsageError("waypoints must be a numeric (K, 3) array of ENU metres") from None
    if wps.ndim != 2 or wps.shape[1] != 3:
        raise UsageError(f"waypoints must have shape (K, 3), got {wps.shape}")
    if wps.shape[0] == 0:
        raise UsageError("no waypoints to compile (the path is empty)")
    bad = np.flatnonzero(~np.isfinite(wps).all(axis=1))
    if bad.size:
        raise UsageError(f"waypoint {int(bad[0])} is not finite: {wps[bad[0]].tolist()}")
    return wps


def _positional(seq: int, command: int, lat: float, lon: float, alt: float, *,
                p1: float = 0.0, p2: float = 0.0, p3: float = 0.0, p4: float = math.nan) -> MissionItem:
    return MissionItem(seq=seq, frame=MavFrame.GLOBAL_RELATIVE_ALT_INT, command=command,
                       param1=p1, param2=p2, param3=p3, param4=p4,
                       x=round(lat * 1e7), y=round(lon * 1e7), z=float(alt))


def _end_item(spec: MissionSpec, goal: tuple[float, float, float]) -> MissionItem:
    """The last item: RTL, LAND at the goal, or a (timed) loiter at the goal."""
    end = spec.mission.end
    lat, lon, alt = goal
    if end == "rtl":
        return MissionItem(seq=0, frame=MavFrame.MISSION, command=MavCmd.NAV_RETURN_TO_LAUNCH, param4=0.0)
    if end == "land":
        # z is the ground altitude in the relative frame: 0 = home level (both autopilots land on contact).
        return _positional(0, MavCmd.NAV_LAND, lat, lon, 0.0)
    if end == "loiter":
        if spec.mission.loiter_time_s > 0:
            # param4 of LOITER_TIME is the fixed-wing exit xtrack flag (0 = leave from the centre).
            return _positional(0, MavCmd.NAV_LOITER_TIME, lat, lon, alt, p1=spec.mission.loiter_time_s, p4=0.0)
        return _positional(0, MavCmd.NAV_LOITER_UNLIM, lat, lon, alt)
    raise UsageError(f"unknown mission end {end!r} (expected rtl, land or loiter)")


def compile_mission(waypoints_enu: ArrayLike, spec: MissionSpec, *, autopilot: str | None = None) -> MissionPlan:
    """Compile the planner's waypoints ((K, 3) ENU metres, [0] = start, [-1] = goal) to a mission.

    ``autopilot`` overrides ``spec.mission.autopilot``. Raises UsageError for an empty or non-finite
    path, an unknown autopilot, or a mission longer than the profile allows.
    """
    profile = _profile(spec, autopilot)
    wps = _checked_waypoints(waypoints_enu)
    lat, lon, alt = enu_to_geodetic(wps, spec.home)
    vehicle = spec.vehicle
    if not vehicle.acceptance_radius_m > 0:  # 0 would mean "vehicle default", never what the plan meant
        raise UsageError(f"acceptance radius must be > 0 m, got {vehicle.acceptance_radius_m}")

    takeoff_alt = float(alt[0])
    if takeoff_alt < MIN_TAKEOFF_ALT_M:
        log.warning("start altitude %.2f m is below %.1f m: NAV_TAKEOFF climbs to %.1f m first",
                    takeoff_alt, MIN_TAKEOFF_ALT_M, MIN_TAKEOFF_ALT_M)
        takeoff_alt = MIN_TAKEOFF_ALT_M

    items: list[MissionItem] = [
        _positional(0, MavCmd.NAV_TAKEOFF, lat[0], lon[0], takeoff_alt),
        MissionItem(seq=0, frame=MavFrame.MISSION, command=MavCmd.DO_CHANGE_SPEED,
                    param1=SPEED_TYPE_GROUNDSPEED, param2=vehicle.cruise_speed_m_s, param3=-1.0, param4=0.0),
    ]
    items += [_positional(0, MavCmd.NAV_WAYPOINT, la, lo, al, p2=vehicle.acceptance_radius_m)
              for la, lo, al in zip(lat.tolist(), lon.tolist(), alt.tolist())]
    items.append(_end_item(spec, (float(lat[-1]), float(lon[-1]), float(alt[-1]))))
    items[0] = replace(items[0], current=1)

    home = GeoPoint(spec.home.lat_deg, spec.home.lon_deg, spec.home.alt_amsl_m)
    mission = tuple(profile.native(item) for item in profile.with_home_item(renumber(items), home))
    if len(mission) > profile.max_mission_items:
        raise UsageError(f"mission has {len(mission)} items, more than {profile.name} accepts "
                         f"({profile.max_mission_items}); simplify the path")
    metadata: dict[str, object] = {
        "takeoff_alt_m": takeoff_alt,
        "cruise_speed_m_s": vehicle.cruise_speed_m_s,
        "acceptance_radius_m": vehicle.acceptance_radius_m,
        "end": spec.mission.end,
        "waypoints": int(wps.shape[0]),
    }
    if profile.acceptance_radius_param is not None:
        metadata["acceptance_radius_param"] = profile.acceptance_radius_param
    return MissionPlan(mission=mission, home=home, autopilot=profile.name, metadata=metadata)


def compile_fence(spec: MissionSpec, autopilot: str | None = None, *, margin_m: float = 0.0) -> tuple[MissionItem, ...]:
    """The map bounds' x/y rectangle, grown by ``margin_m``, as one 4-vertex inclusion polygon.

    Items: cmd NAV_FENCE_POLYGON_VERTEX_INCLUSION, param1 = 4 (vertex count), frame GLOBAL_INT (PX4) or
    GLOBAL (ArduPilot; no altitude either way), mission_type FENCE, current=1 on the first vertex and
    autocontinue 0 (what MAVSDK's QGC importer produces; MAVSDK refuses a list without exactly one
    current item). Vertices run counter-clockwise seen from above. A start or goal on the map edge lies on the fence line, so a
    small positive ``margin_m`` is advisable when flying.
    """
    profile = _profile(spec, autopilot)
    if not math.isfinite(margin_m) or margin_m < 0:
        raise UsageError(f"fence margin must be a finite number >= 0, got {margin_m}")
    (x0, y0, _), (x1, y1, _) = spec.bounds.min, spec.bounds.max
    x0, y0, x1, y1 = x0 - margin_m, y0 - margin_m, x1 + margin_m, y1 + margin_m
    corners = np.array([[x0, y0, 0.0], [x1, y0, 0.0], [x1, y1, 0.0], [x0, y1, 0.0]])
    lat, lon, _ = enu_to_geodetic(corners, spec.home)
    fence = tuple(profile.native(
        MissionItem(seq=i, frame=MavFrame.GLOBAL_INT, command=MavCmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                    param1=float(len(corners)), param2=0.0, param3=0.0, param4=0.0,
                    x=round(la * 1e7), y=round(lo * 1e7), z=0.0,
                    current=1 if i == 0 else 0, autocontinue=0, mission_type=MissionType.FENCE))
        for i, (la, lo) in enumerate(zip(lat.tolist(), lon.tolist())))
    if len(fence) > profile.max_fence_items:
        raise UsageError(f"fence has {len(fence)} items, more than {profile.name} accepts ({profile.max_fence_items})")
    return fence


def compile_plan(waypoints_enu: ArrayLike, spec: MissionSpec, autopilot: str | None = None) -> MissionPlan:
    """Mission + geofence (if ``spec.mission.fence``) + home + autopilot, ready to export or upload.

    With a fence, ``metadata["fence_alt_max_m"]`` is the ceiling (bounds z max, metres above home) and
    ``metadata["fence_alt_max_param"]`` names the autopilot parameter that enforces it.
    """
    plan = compile_mission(waypoints_enu, spec, autopilot=autopilot)
    if not spec.mission.fence:
        return plan
    profile = profile_for(plan.autopilot)
    metadata = {**plan.metadata, "fence_alt_max_m": float(spec.bounds.max[2]),
                "fence_alt_max_param": profile.fence_alt_max_param}
    return replace(plan, fence=compile_fence(spec, plan.autopilot), metadata=metadata)
