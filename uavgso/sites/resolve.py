"""A mission file's site inputs -> the plain ENU mission every later stage reads.

``obstacles_from`` files (paths relative to the mission file) are read into prism and no-fly obstacles
(``uavgso.sites.geojson``, ``uavgso.sites.planfence``); geodetic ``start``/``goal`` become ENU points around
``home`` (x, y their position, z their ``height_m``); ``bounds: auto`` becomes the box around the obstacles,
the start and the goal, ``AUTO_PADDING_M`` wider on every side (or the inclusion fence's box, when a
``.plan`` fence has one), from the altitude band's bottom to its top (without ``altitude``: from 0 to
``AUTO_HEADROOM_M`` above the highest building, start or goal); ``altitude`` narrows given bounds to its
band. The area outside a ``.plan`` inclusion fence becomes a no-fly zone. Every footprint must be a valid
polygon, and the start and goal inside the band and the inclusion fence.

A site mission that names no planner gets ``anyangle``, the planner that runs on sites. The result has no
``obstacles_from`` left: dumped, it is a self-contained ENU mission.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import shapely
from shapely.geometry import Polygon, box

from ..errors import MissionFileError
from ..geo import geodetic_to_enu
from ..spec import (Bounds, BoxSpec, CylinderSpec, GeodeticPoint, GeoJsonSource, MissionSpec, NoFlySpec, PlannerSpec,
                    PrismSpec, Vec3)
from .geojson import read_geojson
from .planfence import read_plan_fence
from .prisms import footprint, polygon_problem

AUTO_PADDING_M = 20.0
AUTO_HEADROOM_M = 10.0
SITE_PLANNER = "anyangle"


def _point(p: Vec3 | GeodeticPoint, spec: MissionSpec) -> Vec3:
    if isinstance(p, GeodeticPoint):
        x, y, _ = geodetic_to_enu(p.lat_deg, p.lon_deg, 0.0, spec.home)[0]
        return (float(x), float(y), float(p.height_m))
    return p


def _check_polygons(obstacles: list, source: str) -> None:
    for k, ob in enumerate(obstacles):
        if isinstance(ob, PrismSpec):
            ring = ob.footprint
        elif isinstance(ob, NoFlySpec) and ob.polygon is not None:
            ring = ob.polygon
        else:
            continue
        problem = polygon_problem(footprint(ring, ob.holes))
        if problem:
            where = ob.source or f"obstacles.{k}"
            raise MissionFileError(f"{source}: {where}: not a valid polygon: {problem} (ENU metres)")


def _xy_extent(obstacles: list, points: list[Vec3]) -> tuple[np.ndarray, np.ndarray]:
    xy = [np.array([p[:2] for p in points], float)]
    for ob in obstacles:
        if isinstance(ob, PrismSpec):
            xy.append(np.asarray(ob.footprint, float))
        elif isinstance(ob, NoFlySpec):
            xy.append(np.asarray(ob.polygon, float) if ob.polygon is not None else
                      np.asarray(ob.center, float) + ob.radius_m * np.array([[-1, -1], [1, 1]]))
        elif isinstance(ob, BoxSpec):
            xy.append(np.array([ob.min[:2], ob.max[:2]], float))
        else:  # a cylinder or a threat area
            xy.append(np.asarray(ob.center, float) + ob.radius_m * np.array([[-1, -1], [1, 1]]))
    allxy = np.concatenate(xy)
    return allxy.min(axis=0), allxy.max(axis=0)


def _z_range(spec: MissionSpec, obstacles: list, points: list[Vec3]) -> tuple[float, float]:
    if spec.altitude is not None:
        return spec.altitude.min_height_m, spec.altitude.max_height_m
    tops = [ob.z[1] for ob in obstacles if isinstance(ob, (PrismSpec, CylinderSpec))]
    tops += [ob.max[2] for ob in obstacles if isinstance(ob, BoxSpec)]
    return 0.0, max(tops + [p[2] for p in points]) + AUTO_HEADROOM_M


def _bounds(spec: MissionSpec, obstacles: list, points: list[Vec3], inclusion, source: str) -> Bounds:
    if spec.bounds != "auto":
        lo, hi = list(spec.bounds.min), list(spec.bounds.max)
        if spec.altitude is not None:
            lo[2], hi[2] = max(lo[2], spec.altitude.min_height_m), min(hi[2], spec.altitude.max_height_m)
            if hi[2] < lo[2]:
                raise MissionFileError(f"{source}: altitude: the band [{spec.altitude.min_height_m}, "
                                       f"{spec.altitude.max_height_m}] m misses bounds z "
                                       f"[{spec.bounds.min[2]}, {spec.bounds.max[2]}]")
        return Bounds(min=tuple(lo), max=tuple(hi))
    if inclusion is not None:
        x0, y0, x1, y1 = inclusion.bounds
        lo_xy, hi_xy = np.array([x0, y0]), np.array([x1, y1])
    else:
        lo_xy, hi_xy = _xy_extent(obstacles, points)
        lo_xy, hi_xy = lo_xy - AUTO_PADDING_M, hi_xy + AUTO_PADDING_M
    z0, z1 = _z_range(spec, obstacles, points)
    return Bounds(min=(float(lo_xy[0]), float(lo_xy[1]), float(z0)), max=(float(hi_xy[0]), float(hi_xy[1]), float(z1)))


def _outside(inclusion, bounds: Bounds, label: str) -> list[NoFlySpec]:
    """The map outside the inclusion area, as no-fly polygons (holes where the inclusion area is)."""
    x0, y0, _ = bounds.min
    x1, y1, _ = bounds.max
    rest = box(x0 - 1.0, y0 - 1.0, x1 + 1.0, y1 + 1.0).difference(inclusion)
    parts = [rest] if isinstance(rest, Polygon) else list(getattr(rest, "geoms", []))
    return [NoFlySpec(type="no_fly", polygon=np.asarray(p.exterior.coords)[:-1].tolist(),
                      holes=[np.asarray(h.coords)[:-1].tolist() for h in p.interiors], source=label)
            for p in parts if isinstance(p, Polygon) and p.area > 0]


def _check_point(name: str, p: Vec3, spec: MissionSpec, inclusion, fences: str, source: str) -> None:
    band = spec.altitude
    if band is not None and not band.min_height_m <= p[2] <= band.max_height_m:
        raise MissionFileError(f"{source}: {name}: height {p[2]:g} m is outside the altitude band "
                               f"[{band.min_height_m:g}, {band.max_height_m:g}] m")
    if inclusion is not None and not shapely.intersects_xy(inclusion, p[0], p[1]):
        raise MissionFileError(f"{source}: {name}: {[round(v, 2) for v in p]} is outside the inclusion fence "
                               f"of {fences}")


def resolve_site(spec: MissionSpec, base_dir: Path, source: str = "<mission>") -> MissionSpec:
    """The mission with its site inputs resolved (see the module docstring); unchanged when it has none."""
    if not (spec.has_site_inputs or spec.is_site):
        return spec
    obstacles = list(spec.obstacles)
    inclusions: list[Polygon] = []
    fence_files: list[str] = []
    for src in spec.obstacles_from:
        name = src.geojson if isinstance(src, GeoJsonSource) else src.plan_fence
        path = Path(name).expanduser()
        path = path if path.is_absolute() else base_dir / path
        if isinstance(src, GeoJsonSource):
            obstacles += read_geojson(path, src, spec.home)
        else:
            fence = read_plan_fence(path, spec.home)
            obstacles += fence.no_fly
            inclusions += fence.inclusions
            fence_files.append(path.name)
    _check_polygons(obstacles, source)
    start, goal = _point(spec.start, spec), _point(spec.goal, spec)
    inclusion = shapely.union_all(inclusions) if inclusions else None
    fences = ", ".join(fence_files)
    for name, p in (("start", start), ("goal", goal)):
        _check_point(name, p, spec, inclusion, fences, source)
    bounds = _bounds(spec, obstacles, [start, goal], inclusion, source)
    if inclusion is not None:
        obstacles += _outside(inclusion, bounds, f"outside the inclusion fence of {fences}")
    update: dict[str, object] = {"obstacles": obstacles, "obstacles_from": [], "start": start, "goal": goal,
                                 "bounds": bounds}
    if any(isinstance(ob, (PrismSpec, NoFlySpec)) for ob in obstacles) and "algorithm" not in spec.planner.model_fields_set:
        update["planner"] = PlannerSpec(**{**spec.planner.model_dump(), "algorithm": SITE_PLANNER})
    return spec.model_copy(update=update)
