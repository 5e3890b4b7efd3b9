"""A QGroundControl ``.plan`` file's geofence -> no-fly zones and the map's inclusion area, in ENU.

The file is read and checked as every ``.plan`` is (``uavgso.mission.planfile``: one-line errors naming the
JSON path, latitudes and radii checked); its mission and rally points are ignored. Exclusion polygons and
circles become no-fly zones at every height. Inclusion polygons and circles bound the map: the vehicle may
fly inside their union only, so ``uavgso.sites.resolve`` makes the rest of the map a no-fly zone. A circle
used as an inclusion is replaced by the 64-gon inscribed in it (inside it, on the side of safety).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from shapely.geometry import Polygon

from ..errors import MissionFileError
from ..files import read_text_file
from ..geo import geodetic_to_enu
from ..mission.items import MavCmd, MissionItem
from ..mission.planfile import plan_from_json
from ..spec import Home, NoFlySpec
from .prisms import polygon_problem

INSCRIBED_SIDES = 64


@dataclass(frozen=True)
class Fence:
    """The geofence of a ``.plan`` file in ENU: no-fly zones and inclusion polygons."""

    no_fly: list[NoFlySpec]
    inclusions: list[Polygon]


def _enu(items: list[MissionItem], home: Home) -> np.ndarray:
    lat = np.array([it.x / 1e7 for it in items])
    lon = np.array([it.y / 1e7 for it in items])
    return geodetic_to_enu(lat, lon, 0.0, home)[:, :2]


def read_plan_fence(path: Path, home: Home) -> Fence:
    """The geofence of the ``.plan`` file ``path``; MissionFileError for a malformed file or fence."""
    plan = plan_from_json(read_text_file(path, "plan file"), source=str(path))
    no_fly: list[NoFlySpec] = []
    inclusions: list[Polygon] = []
    fence = list(plan.fence)
    i, polygons, circles = 0, 0, 0
    while i < len(fence):
        item = fence[i]
        if item.command in (MavCmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION, MavCmd.NAV_FENCE_POLYGON_VERTEX_EXCLUSION):
            count = int(item.param1)
            ring = _enu(fence[i:i + count], home)
            where = f"{path.name} geoFence.polygons[{polygons}]"
            problem = polygon_problem(Polygon(ring))
            if problem:
                raise MissionFileError(f"{path}: geoFence.polygons[{polygons}]: not a valid polygon: {problem} "
                                       "(ENU metres around home)")
            if item.command == MavCmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION:
                inclusions.append(Polygon(ring))
            else:
                no_fly.append(NoFlySpec(type="no_fly", polygon=ring.tolist(), source=where))
            polygons += 1
            i += count
            continue
        if item.command in (MavCmd.NAV_FENCE_CIRCLE_INCLUSION, MavCmd.NAV_FENCE_CIRCLE_EXCLUSION):
            (x, y), r = _enu([item], home)[0], float(item.param1)
            where = f"{path.name} geoFence.circles[{circles}]"
            if item.command == MavCmd.NAV_FENCE_CIRCLE_INCLUSION:
                a = np.linspace(0.0, 2.0 * np.pi, INSCRIBED_SIDES, endpoint=False)
                inclusions.append(Polygon(np.column_stack([x + r * np.cos(a), y + r * np.sin(a)])))
            else:
                no_fly.append(NoFlySpec(type="no_fly", center=(float(x), float(y)), radius_m=r, source=where))
            circles += 1
        i += 1  # a return point (NAV_FENCE_RETURN_POINT) bounds nothing
    if not no_fly and not inclusions:
        raise MissionFileError(f"{path}: the geofence has no polygon and no circle")
    return Fence(no_fly, inclusions)
