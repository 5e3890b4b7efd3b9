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
ArduPilot, as each stores it), and a site's no-fly zones as exclusion polygons and circles. Fence items
carry no altitude: the ceiling (bounds z max) is recorded in
``MissionPlan.metadata["fence_alt_max_m"]`` and must be set as a parameter on the vehicle (PX4
``GF_MAX_VER_DIST``, ArduPilot ``FENCE_ALT_MAX``).
"""

from __future__ import annotations

import logging
import math
from dataclasses import replace

import numpy as np
from numpy.typing import ArrayLike

from ..autopilot.profiles import AutopilotProfile, profile_for, renumber
from ..errors import UsageError
from ..geo import enu_to_geodetic
from ..spec import MissionSpec
from .items import GeoPoint, MavCmd, MavFrame, MissionItem, MissionPlan, MissionType
from .validate import validate_plan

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


def _mission_list(items: list[MissionItem], home: GeoPoint, profile: AutopilotProfile) -> tuple[MissionItem, ...]:
    """The items numbered, with the autopilot's home item if it has one, in its native form; refused if
    they cannot fit."""
    mission = tuple(profile.native(item) for item in profile.with_home_item(renumber(items), home))
    if len(mission) > profile.max_mission_items:
        raise UsageError(f"mission has {len(mission)} items, more than {profile.name} accepts "
                         f"({profile.max_mission_items}); simplify the path")
    return mission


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
    mission = _mission_list(items, home, profile)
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


def compile_fence(spec: MissionSpec, autopilot: str | None = None, *, margin_m: float = 0.0,
                  include_enu: ArrayLike | None = None) -> tuple[MissionItem, ...]:
    """The map bounds' x/y rectangle, grown by ``margin_m``, as one 4-vertex inclusion polygon; then, for a
    site, its no-fly zones as exclusion polygons and circles (``uavgso.sites.fence``).

    ``include_enu`` (N, 3): points the rectangle is first widened to contain (e.g. where the vehicle
    takes off, when that is outside the map).

    Items: cmd NAV_FENCE_POLYGON_VERTEX_INCLUSION, param1 = 4 (vertex count), frame GLOBAL_INT (PX4) or
    GLOBAL (ArduPilot; no altitude either way), mission_type FENCE, current=1 on the first vertex and
    autocontinue 0 (what MAVSDK's QGC importer produces; MAVSDK refuses a list without exactly one
    current item). Vertices run counter-clockwise seen from above. A start or goal on the map edge lies on
    the fence line, so a
    small positive ``margin_m`` is advisable when flying.
    """
    profile = _profile(spec, autopilot)
    if not math.isfinite(margin_m) or margin_m < 0:
        raise UsageError(f"fence margin must be a finite number >= 0, got {margin_m}")
    (x0, y0, _), (x1, y1, _) = spec.bounds.min, spec.bounds.max
    if include_enu is not None:
        extra = np.atleast_2d(np.asarray(include_enu, dtype=np.float64))
        if len(extra):
            x0, y0 = min(x0, float(extra[:, 0].min())), min(y0, float(extra[:, 1].min()))
            x1, y1 = max(x1, float(extra[:, 0].max())), max(y1, float(extra[:, 1].max()))
    x0, y0, x1, y1 = x0 - margin_m, y0 - margin_m, x1 + margin_m, y1 + margin_m
    corners = np.array([[x0, y0, 0.0], [x1, y0, 0.0], [x1, y1, 0.0], [x0, y1, 0.0]])
    lat, lon, _ = enu_to_geodetic(corners, spec.home)
    fence = tuple(profile.native(
        MissionItem(seq=i, frame=MavFrame.GLOBAL_INT, command=MavCmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                    param1=float(len(corners)), param2=0.0, param3=0.0, param4=0.0,
                    x=round(la * 1e7), y=round(lo * 1e7), z=0.0,
                    current=1 if i == 0 else 0, autocontinue=0, mission_type=MissionType.FENCE))
        for i, (la, lo) in enumerate(zip(lat.tolist(), lon.tolist())))
    if spec.is_site:  # and the site's no-fly zones, as exclusion polygons and circles
        from ..sites.fence import exclusion_items

        fence = renumber(fence + tuple(exclusion_items(spec, profile)))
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


# ---------------------------------------------------------------------------------------------- flights

#: The flight fence extends this far beyond the map (and the launch point): a start or goal on the map's
#: edge must not put the vehicle on the fence line, where its position noise alone would breach it.
FLIGHT_FENCE_MARGIN_M = 2.0
#: Waypoints closer than this to the previous one are dropped from a flight path (duplicates).
_SAME_POINT_M = 0.02


def _turn_deg(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> float:
    u, v = b - a, c - b
    nu, nv = float(np.linalg.norm(u)), float(np.linalg.norm(v))
    if nu < 1e-9 or nv < 1e-9:
        return 0.0
    return math.degrees(math.acos(max(-1.0, min(1.0, float(np.dot(u, v)) / (nu * nv)))))


def compile_flight_plan(path_enu: ArrayLike, spec: MissionSpec, autopilot: str, *, yaw_deg: float = 0.0,
                        speed_m_s: float | None = None, ground_amsl_m: float | None = None) -> MissionPlan:
    """The mission ``uavgso fly --mode auto`` flies: ``path_enu`` (K, 3) from the launch point on the
    ground ([0], z = 0) up to the takeoff point ([1], straight above it) and on through the lead-in and the
    planned waypoints to the goal ([-1]).

    Unlike :func:`compile_plan` (the form for export and upload) it is built for the autopilot's own
    navigation, with the choices of :mod:`uavgso.autopilot.navigation`: NAV_TAKEOFF where the vehicle stands
    (PX4 would otherwise fly diagonally at low height to a takeoff point elsewhere); DO_CHANGE_SPEED to
    ``speed_m_s`` (at most the mission's cruise speed); a NAV_WAYPOINT with a hold at every point from the
    takeoff point on, so every corner is a stop and the flown track stays on the straight legs (the takeoff
    point itself lets the climb settle before the first leg), and where the autopilot overshoots its stops
    (PX4: climbs at 3 m/s) a second stop ``approach_stop_m`` before each corner on the leg into it, so that
    the overshoot stays on the leg and the corner is reached slowly; a fixed yaw where it is honoured;
    the mission's end; every item in the autopilot's native form (:attr:`AutopilotProfile.native`);
    and a fence around the map and the launch point, ``FLIGHT_FENCE_MARGIN_M`` wider; the whole is validated
    (:func:`uavgso.mission.validate.validate_plan`). Where the autopilot
    flies AMSL altitudes better (PX4), ``ground_amsl_m`` (the vehicle's altitude estimate where it stands)
    is plan height 0 and positional items carry AMSL altitudes.
    """
    from ..autopilot.navigation import navigation_for

    profile = profile_for(autopilot)
    nav = navigation_for(profile.name)
    pts = _checked_waypoints(path_enu)
    if len(pts) < 2:
        raise UsageError("a flight path needs the launch point and at least one waypoint")
    keep = [0] + [i for i in range(1, len(pts)) if np.linalg.norm(pts[i] - pts[i - 1]) > _SAME_POINT_M]
    pts = pts[keep]
    vehicle = spec.vehicle
    speed = vehicle.cruise_speed_m_s if speed_m_s is None else min(float(speed_m_s), vehicle.cruise_speed_m_s)
    if not speed > 0:
        raise UsageError(f"flight speed must be > 0 m/s, got {speed}")
    lat, lon, alt = enu_to_geodetic(pts, spec.home)
    takeoff_alt = max(float(alt[1]), MIN_TAKEOFF_ALT_M)
    items: list[MissionItem] = [
        _positional(0, MavCmd.NAV_TAKEOFF, float(lat[0]), float(lon[0]), takeoff_alt, p4=math.nan),
        MissionItem(seq=0, frame=MavFrame.MISSION, command=MavCmd.DO_CHANGE_SPEED,
                    param1=SPEED_TYPE_GROUNDSPEED, param2=speed, param3=-1.0, param4=0.0),
    ]
    holds: list[bool] = []
    approaches = 0
    for k in range(1, len(pts)):
        last = k == len(pts) - 1
        turning = last or k == 1 or _turn_deg(pts[k - 1], pts[k], pts[k + 1]) > 1.0
        p1, p2, p3, p4 = nav.waypoint_params(yaw_deg)
        leg = pts[k] - pts[k - 1]
        length = float(np.linalg.norm(leg))
        if turning and k > 1 and nav.approach_stop_m and length > nav.approach_stop_m + 0.5:
            # a stop short of the corner: the overshoot of a fast leg stays on the leg, and the last metre is slow
            a = pts[k] - leg / length * nav.approach_stop_m
            la, lo, al = enu_to_geodetic(a[None, :], spec.home)
            items.append(_positional(0, MavCmd.NAV_WAYPOINT, float(la[0]), float(lo[0]), float(al[0]),
                                     p1=p1, p2=p2, p3=p3, p4=p4))
            approaches += 1
        if not turning:
            p1 = 0.0
        holds.append(turning)
        items.append(_positional(0, MavCmd.NAV_WAYPOINT, float(lat[k]), float(lon[k]), float(alt[k]),
                                 p1=p1, p2=p2, p3=p3, p4=p4))
    items.append(_end_item(spec, (float(lat[-1]), float(lon[-1]), float(alt[-1]))))
    items[0] = replace(items[0], current=1)
    if nav.absolute_altitudes:
        if ground_amsl_m is None or not math.isfinite(ground_amsl_m):
            raise UsageError(f"a {profile.name} flight mission needs the vehicle's ground altitude (AMSL)")
        items = [replace(item, frame=MavFrame.GLOBAL_INT, z=float(ground_amsl_m) + float(item.z))
                 if item.frame == MavFrame.GLOBAL_RELATIVE_ALT_INT else item for item in items]
    home = GeoPoint(spec.home.lat_deg, spec.home.lon_deg, spec.home.alt_amsl_m)
    mission = _mission_list(items, home, profile)
    metadata: dict[str, object] = {
        "takeoff_alt_m": takeoff_alt, "cruise_speed_m_s": speed, "end": spec.mission.end,
        "waypoints": len(pts) - 1, "hold_s": nav.waypoint_params(yaw_deg)[0], "holds": sum(holds),
        "approach_stops": approaches,
        "acceptance_radius_m": nav.acceptance_m, "acceptance_param": nav.acceptance_param,
        "yaw_deg": yaw_deg if nav.fixed_yaw else None, "flight_path_enu": pts.tolist(),
        "altitudes": f"AMSL, plan height 0 at {ground_amsl_m:.2f} m" if nav.absolute_altitudes
        else "relative to home",
    }
    fence: tuple[MissionItem, ...] = ()
    if spec.mission.fence:
        fence = compile_fence(spec, profile.name, margin_m=FLIGHT_FENCE_MARGIN_M, include_enu=pts[:1])
        metadata.update({"fence_alt_max_m": float(spec.bounds.max[2]),
                         "fence_alt_max_param": profile.fence_alt_max_param})
    plan = MissionPlan(mission=mission, fence=fence, home=home, autopilot=profile.name, metadata=metadata)
    return validate_plan(plan, "flight mission")  # it goes to the vehicle without passing a file
