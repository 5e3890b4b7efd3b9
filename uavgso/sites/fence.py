"""A site's no-fly zones as geofence exclusion items (``MAV_CMD_NAV_FENCE_*_EXCLUSION``), beside the map's
inclusion polygon that ``uavgso.mission.compiler.compile_fence`` makes from the bounds.

A no-fly circle is one NAV_FENCE_CIRCLE_EXCLUSION (centre, radius in param1); a no-fly polygon is a run of
NAV_FENCE_POLYGON_VERTEX_EXCLUSION vertices (param1 the count). The zones are exported as drawn (the plan keeps
the safety margin from them; the fence is the line itself). A fence polygon has no holes, so a zone with
holes (the area outside a ``.plan`` inclusion fence is one: the map's box with the fence as its hole) is cut
by a vertical line through a point inside each hole into pieces without any (shapely): together the pieces
cover the zone exactly, and nothing of its holes. Items are in the frame each autopilot stores
(``AutopilotProfile.native``), polygons before circles (as a ``.plan`` file lists them), numbered after the
inclusion polygon.
"""

from __future__ import annotations

import numpy as np
from shapely.geometry import Polygon, box

from ..geo import enu_to_geodetic
from ..mission.items import MavCmd, MavFrame, MissionItem, MissionType
from ..autopilot.profiles import AutopilotProfile
from ..spec import MissionSpec, NoFlySpec
from .prisms import footprint


def without_holes(polygon: Polygon) -> list[Polygon]:
    """Polygons without holes whose union is ``polygon``: cut at x through a point inside each hole."""
    if not polygon.interiors:
        return [polygon]
    x0, y0, x1, y1 = polygon.bounds
    cuts = sorted({float(Polygon(h).representative_point().x) for h in polygon.interiors})
    edges = [x0 - 1.0, *cuts, x1 + 1.0]
    pieces: list[Polygon] = []
    for a, b in zip(edges[:-1], edges[1:]):
        part = polygon.intersection(box(a, y0 - 1.0, b, y1 + 1.0))
        pieces += [g for g in getattr(part, "geoms", [part]) if isinstance(g, Polygon) and g.area > 0]
    return pieces  # a cut runs through every hole, so no piece holds one whole


def _item(command: int, x: float, y: float, param1: float, spec: MissionSpec) -> MissionItem:
    lat, lon, _ = enu_to_geodetic(np.array([[x, y, 0.0]]), spec.home)
    return MissionItem(seq=0, frame=MavFrame.GLOBAL_INT, command=command, param1=float(param1), param2=0.0,
                       param3=0.0, param4=0.0, x=round(float(lat[0]) * 1e7), y=round(float(lon[0]) * 1e7), z=0.0,
                       autocontinue=0, mission_type=MissionType.FENCE)


def exclusion_items(spec: MissionSpec, profile: AutopilotProfile) -> list[MissionItem]:
    """The no-fly zones of ``spec`` as fence items (seq 0, current 0: the caller numbers the list)."""
    polygons: list[MissionItem] = []
    circles: list[MissionItem] = []
    for ob in spec.obstacles:
        if not isinstance(ob, NoFlySpec):
            continue
        if ob.polygon is None:
            assert ob.center is not None and ob.radius_m is not None
            circles.append(_item(MavCmd.NAV_FENCE_CIRCLE_EXCLUSION, *ob.center, ob.radius_m, spec))
            continue
        for piece in without_holes(footprint(ob.polygon, ob.holes)):
            ring = np.asarray(piece.exterior.coords)[:-1]
            polygons += [_item(MavCmd.NAV_FENCE_POLYGON_VERTEX_EXCLUSION, x, y, len(ring), spec) for x, y in ring]
    return [profile.native(item) for item in polygons + circles]  # the order of a .plan's geoFence
