"""A small site for the tests and the benchmark: buildings and a no-fly zone as GeoJSON, a QGroundControl
``.plan`` geofence and the mission file that flies across them, written into a directory.

Drawn in the ENU frame around ``HOME`` (metres), then written as the files a user would have (lon/lat):

- ``buildings.geojson``: a 15 m block to fly over (``height`` a number), a 100 m tower above the 60 m
  ceiling across the straight line (``height`` "100 m"), a courtyard block (``building:levels`` 4, no
  ``height``: 12 m) and a MultiPolygon of two 8 m houses;
- ``nofly.geojson``: one no-fly polygon (``kind: no_fly``);
- ``site.plan``: an exclusion circle and the inclusion polygon that bounds the map;
- ``site.yaml``: start and goal as coordinates, ``bounds: auto``, the 5-60 m altitude band, no planner named.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ..geo import enu_to_geodetic
from ..mission.items import GeoPoint, MavCmd, MavFrame, MissionItem, MissionPlan, MissionType
from ..mission.planfile import plan_to_json
from ..spec import Home

HOME = Home(lat_deg=52.52, lon_deg=13.405, alt_amsl_m=35.0)
START_ENU = (0.0, 0.0, 10.0)
GOAL_ENU = (200.0, 0.0, 12.0)
CEILING_M = 60.0


def lonlat(points: Any, home: Home = HOME) -> list[list[float]]:
    """ENU (x, y) points around ``home`` as [lon, lat] positions."""
    xy = np.asarray(points, float)
    lat, lon, _ = enu_to_geodetic(np.column_stack([xy, np.zeros(len(xy))]), home)
    return np.column_stack([lon, lat]).tolist()


def latlon(x: float, y: float, home: Home = HOME) -> tuple[float, float]:
    lat, lon, _ = enu_to_geodetic(np.array([[x, y, 0.0]]), home)
    return float(lat[0]), float(lon[0])


def rect(x0: float, y0: float, x1: float, y1: float, home: Home = HOME) -> list[list[float]]:
    """A closed counter-clockwise ring as [lon, lat] positions."""
    return lonlat([(x0, y0), (x1, y0), (x1, y1), (x0, y1), (x0, y0)], home)


def feature(rings: list, props: dict[str, Any], fid: str, kind: str = "Polygon") -> dict[str, Any]:
    return {"type": "Feature", "id": fid, "geometry": {"type": kind, "coordinates": rings}, "properties": props}


def buildings_doc(home: Home = HOME) -> dict[str, Any]:
    return {"type": "FeatureCollection", "features": [
        feature([rect(40, -15, 60, 15, home)], {"height": 15}, "low-1"),
        feature([rect(100, -40, 115, 40, home)], {"height": "100 m"}, "tower-1"),
        feature([rect(140, -60, 180, -20, home), rect(150, -50, 170, -30, home)[::-1]], {"building:levels": "4"},
                "court-1"),
        feature([[rect(20, 40, 30, 50, home)], [rect(35, 40, 45, 50, home)]], {"height": 8.0}, "pair-1",
                "MultiPolygon"),
    ]}


def nofly_doc(home: Home = HOME) -> dict[str, Any]:
    return {"type": "FeatureCollection", "features": [feature([rect(150, 20, 170, 40, home)], {}, "zone-1")]}


def fence_plan(home: Home = HOME) -> MissionPlan:
    """A .plan with no mission, an exclusion circle (r 10 m at x 70, y 45) and an inclusion pentagon."""
    def item(cmd: int, x: float, y: float, param1: float) -> MissionItem:
        lat, lon = latlon(x, y, home)
        return MissionItem(seq=0, frame=MavFrame.GLOBAL_INT, command=cmd, param1=param1, param2=0.0, param3=0.0,
                           param4=0.0, x=round(lat * 1e7), y=round(lon * 1e7), autocontinue=0,
                           mission_type=MissionType.FENCE)

    ring = [(-30, -80), (230, -80), (230, 80), (100, 95), (-30, 80)]
    fence = [item(MavCmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION, x, y, len(ring)) for x, y in ring]
    fence.append(item(MavCmd.NAV_FENCE_CIRCLE_EXCLUSION, 70, 45, 10.0))
    fence = [MissionItem(**{**{f: getattr(it, f) for f in it.__slots__}, "seq": k, "current": int(k == 0)})
             for k, it in enumerate(fence)]
    return MissionPlan(mission=(), fence=tuple(fence), home=GeoPoint(home.lat_deg, home.lon_deg, home.alt_amsl_m))


def mission_doc(home: Home = HOME) -> dict[str, Any]:
    slat, slon = latlon(*START_ENU[:2], home)
    glat, glon = latlon(*GOAL_ENU[:2], home)
    return {
        "name": "sample-site",
        "home": {"lat_deg": home.lat_deg, "lon_deg": home.lon_deg, "alt_amsl_m": home.alt_amsl_m},
        "obstacles_from": [{"geojson": "buildings.geojson", "height_property": "height"},
                           {"geojson": "nofly.geojson", "kind": "no_fly"},
                           {"plan_fence": "site.plan"}],
        "start": {"lat_deg": slat, "lon_deg": slon, "height_m": START_ENU[2]},
        "goal": {"lat_deg": glat, "lon_deg": glon, "height_m": GOAL_ENU[2]},
        "bounds": "auto",
        "altitude": {"min_height_m": 5.0, "max_height_m": CEILING_M},
        "grid": {"step_m": 1.0},
        "safety_margin_m": 1.0,
        "vehicle": {"cruise_speed_m_s": 5.0, "max_speed_m_s": 6.0, "max_accel_m_s2": 2.0, "acceptance_radius_m": 1.0},
    }


def write_sample_site(directory: str | Path, *, mission: dict[str, Any] | None = None,
                      buildings: Any = None, nofly: Any = None, plan: str | None = None, home: Home = HOME) -> Path:
    """Write the sample site's four files, drawn around ``home``, into ``directory`` (any of them replaced by
    the arguments: a document, or text as it is) and return the mission file's path."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    texts = {"buildings.geojson": buildings_doc(home) if buildings is None else buildings,
             "nofly.geojson": nofly_doc(home) if nofly is None else nofly}
    for name, doc in texts.items():
        (directory / name).write_text(doc if isinstance(doc, str) else json.dumps(doc))
    (directory / "site.plan").write_text(plan_to_json(fence_plan(home)) if plan is None else plan)
    path = directory / "site.yaml"
    path.write_text(yaml.safe_dump(mission_doc(home) if mission is None else mission, sort_keys=False))
    return path
