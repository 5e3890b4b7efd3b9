"""GeoJSON (RFC 7946) buildings and no-fly zones -> prism and no-fly obstacles in the mission's ENU frame.

A file is a FeatureCollection, a Feature, or a bare Polygon or MultiPolygon. Every feature's geometry is a
Polygon or a MultiPolygon (one obstacle per part) of linear rings: at least four positions [lon, lat] (an
altitude after them is ignored), the last equal to the first, longitudes in [-180, 180] and latitudes in
[-90, 90], the holes inside the outer ring and no ring crossing itself or another (shapely's validity). A
building's height comes from its properties: ``height_property``, else ``levels_property`` times
``level_height_m``, else ``default_height_m``; numbers, or strings of metres such as ``"12"``, ``"12.5 m"``.
``min_height_property`` (default 0, the ground) lifts its bottom. Positions become ENU x, y around home
(pymap3d, on the ground plane): the ground is flat at home's level and heights are above it.

Anything else is a one-line MissionFileError naming the file and the feature (its index and, when it has
one, its id), never a partial site.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import MissionFileError
from ..files import read_text_file
from ..geo import geodetic_to_enu
from ..spec import GeoJsonSource, Home, NoFlySpec, PrismSpec
from .prisms import footprint, polygon_problem

if TYPE_CHECKING:
    from ..spec import MissionSpec

_METRES = re.compile(r"^\s*(\d+(?:\.\d*)?|\.\d+)\s*(?:m|metres|meters)?\s*$")
_NUMBER = re.compile(r"^\s*(\d+(?:\.\d*)?|\.\d+)\s*$")
MAX_SITE_KM = 50.0  # a site farther than this from home is refused: the flat ENU frame no longer holds


class _Bad(Exception):
    """A problem with the file or a feature (the reader adds the file's name)."""


def _reject_constant(name: str) -> float:
    raise _Bad(f"bare {name} is not valid JSON")


def _features(doc: Any) -> list[Any]:
    if not isinstance(doc, dict):
        raise _Bad("not GeoJSON: expected an object with a \"type\"")
    kind = doc.get("type")
    if kind == "FeatureCollection":
        features = doc.get("features")
        if not isinstance(features, list):
            raise _Bad("not GeoJSON: a FeatureCollection needs a \"features\" array")
        return features
    if kind == "Feature":
        return [doc]
    if kind in ("Polygon", "MultiPolygon"):
        return [{"type": "Feature", "geometry": doc, "properties": {}}]
    raise _Bad(f"not GeoJSON buildings: expected a FeatureCollection, Feature, Polygon or MultiPolygon, "
               f"got type {json.dumps(kind)[:40]}")


def _name(i: int, feature: Any) -> str:
    """``features[i]``, with the feature's id where it has one."""
    fid = None
    if isinstance(feature, dict):
        props = feature.get("properties")
        fid = feature.get("id")
        if fid is None and isinstance(props, dict):
            fid = next((props[k] for k in ("id", "@id", "source_id", "osm_id", "name") if k in props), None)
    return f"features[{i}]" + (f" ({str(fid)[:60]})" if fid is not None else "")


def _position(value: Any, where: str) -> tuple[float, float]:
    if not isinstance(value, list) or len(value) < 2:
        raise _Bad(f"{where}: a position must be [lon, lat], got {json.dumps(value)[:40]}")
    lon, lat = value[0], value[1]
    for what, v in (("longitude", lon), ("latitude", lat)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise _Bad(f"{where}: {what} {json.dumps(v)[:40]} is not a finite number")
    if not -180.0 <= lon <= 180.0:
        raise _Bad(f"{where}: longitude {lon} is outside [-180, 180]")
    if not -90.0 <= lat <= 90.0:
        raise _Bad(f"{where}: latitude {lat} is outside [-90, 90]")
    return float(lon), float(lat)


def _ring(value: Any, where: str) -> list[tuple[float, float]]:
    if not isinstance(value, list):
        raise _Bad(f"{where}: a ring must be an array of positions")
    ring = [_position(p, f"{where}[{k}]") for k, p in enumerate(value)]
    if len(ring) < 4:
        raise _Bad(f"{where}: a ring needs at least 4 positions (3 corners and the first again), got {len(ring)}")
    if ring[0] != ring[-1]:
        raise _Bad(f"{where}: the ring is not closed (its last position {list(ring[-1])} is not its first "
                   f"{list(ring[0])})")
    return ring


def _polygons(geometry: Any, where: str) -> list[list[list[tuple[float, float]]]]:
    """The geometry's polygons, each as its rings (outer first) of (lon, lat)."""
    if not isinstance(geometry, dict):
        raise _Bad(f"{where}: no geometry (expected a Polygon or MultiPolygon)")
    kind, coords = geometry.get("type"), geometry.get("coordinates")
    if kind == "Polygon":
        parts = [coords]
    elif kind == "MultiPolygon":
        if not isinstance(coords, list) or not coords:
            raise _Bad(f"{where}: a MultiPolygon needs an array of polygons")
        parts = coords
    else:
        raise _Bad(f"{where}: geometry {json.dumps(kind)[:40]} is not a Polygon or MultiPolygon")
    out = []
    for j, rings in enumerate(parts):
        at = where if kind == "Polygon" else f"{where} polygon {j}"
        if not isinstance(rings, list) or not rings:
            raise _Bad(f"{at}: a polygon needs an array of rings")
        out.append([_ring(r, f"{at} ring {k}") for k, r in enumerate(rings)])
    return out


def _metres(value: Any, pattern: re.Pattern[str]) -> float | None:
    """A number, or a string of one (with an optional metre unit for heights); None when it is neither."""
    if isinstance(value, bool):
        return None
    if isinstance(value, (int, float)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, str):
        m = pattern.match(value)
        return float(m.group(1)) if m else None
    return None


def _property(props: dict[str, Any], key: str, pattern: re.Pattern[str], where: str, what: str) -> float | None:
    if key not in props or props[key] is None:
        return None
    value = _metres(props[key], pattern)
    if value is None or value < 0:
        unit = "levels" if pattern is _NUMBER else "metres"
        raise _Bad(f"{where}: {what} {key!r} = {json.dumps(props[key])[:40]} is not a number of {unit} >= 0")
    return value


def _heights(props: Any, source: GeoJsonSource, where: str) -> tuple[float, float]:
    props = props if isinstance(props, dict) else {}
    top = _property(props, source.height_property, _METRES, where, "height")
    if top is None:
        levels = _property(props, source.levels_property, _NUMBER, where, "levels")
        if levels is not None:
            top = levels * source.level_height_m
    if top is None:
        top = source.default_height_m
    if top is None:
        raise _Bad(f"{where}: no height ({source.height_property!r} or {source.levels_property!r}) and no "
                   "default_height_m")
    bottom = _property(props, source.min_height_property, _METRES, where, "min height") or 0.0
    if top <= bottom:
        raise _Bad(f"{where}: height {top:g} m is not above its min height {bottom:g} m")
    return bottom, top


def _to_enu(polygons: list[list[list[tuple[float, float]]]], home: Home) -> list[list[np.ndarray]]:
    """Every ring of every polygon in ENU x, y (one pymap3d call for the whole file)."""
    rings = [np.asarray(r, float) for poly in polygons for r in poly]
    if not rings:
        return []
    lonlat = np.concatenate(rings)
    xy = geodetic_to_enu(lonlat[:, 1], lonlat[:, 0], 0.0, home)[:, :2]
    far = float(np.max(np.hypot(xy[:, 0], xy[:, 1]))) / 1000.0
    if far > MAX_SITE_KM:
        raise _Bad(f"the site lies up to {far:.0f} km from home ({home.lat_deg}, {home.lon_deg}), more than "
                   f"{MAX_SITE_KM:g} km: is home right?")
    parts = np.split(xy, np.cumsum([len(r) for r in rings])[:-1])
    out, k = [], 0
    for poly in polygons:
        out.append(parts[k:k + len(poly)])
        k += len(poly)
    return out


def read_geojson(path: Path, source: GeoJsonSource, home: Home) -> list[PrismSpec | NoFlySpec]:
    """The obstacles of the GeoJSON file ``path`` (see the module docstring); MissionFileError naming the file
    and the feature for anything malformed."""
    text = read_text_file(path, "GeoJSON file")
    try:
        doc = json.loads(text, parse_constant=_reject_constant)
    except json.JSONDecodeError as exc:
        raise MissionFileError(f"{path}: not GeoJSON (not valid JSON: line {exc.lineno}, column {exc.colno}: "
                               f"{exc.msg})") from None
    except RecursionError:
        raise MissionFileError(f"{path}: not GeoJSON (nested too deeply to read)") from None
    except _Bad as exc:
        raise MissionFileError(f"{path}: not GeoJSON ({exc})") from None
    try:
        return _obstacles(doc, path, source, home)
    except _Bad as exc:
        raise MissionFileError(f"{path}: {exc}") from None


def _obstacles(doc: Any, path: Path, source: GeoJsonSource, home: Home) -> list[PrismSpec | NoFlySpec]:
    parsed = []  # (where, polygons in lon/lat, (bottom, top) or None)
    for i, feature in enumerate(_features(doc)):
        where = _name(i, feature)
        if not isinstance(feature, dict) or feature.get("type") != "Feature":
            raise _Bad(f"{where}: not a GeoJSON Feature")
        polygons = _polygons(feature.get("geometry"), where)
        heights = None if source.kind == "no_fly" else _heights(feature.get("properties"), source, where)
        for j, poly in enumerate(polygons):
            label = where if len(polygons) == 1 else f"{where} polygon {j}"
            problem = polygon_problem(footprint(poly[0], poly[1:]))
            if problem:
                raise _Bad(f"{label}: not a valid polygon: {problem} (lon, lat)")
            parsed.append((label, poly, heights))
    if not parsed:
        raise _Bad("no features: the file holds no polygon")
    enu = _to_enu([poly for _, poly, _ in parsed], home)
    out: list[PrismSpec | NoFlySpec] = []
    for (label, _, heights), rings in zip(parsed, enu):
        ring, holes = rings[0].tolist(), [h.tolist() for h in rings[1:]]
        name = f"{path.name} {label}"
        if heights is None:
            out.append(NoFlySpec(type="no_fly", polygon=ring, holes=holes, source=name))
        else:
            out.append(PrismSpec(type="prism", footprint=ring, holes=holes, z=heights, source=name))
    return out


def buildings_geojson(prisms: list[PrismSpec], home: Home) -> str:
    """The prisms as a GeoJSON FeatureCollection around ``home`` (what ``read_geojson`` reads back): one
    Polygon feature each, rings closed, properties ``height`` and, above the ground, ``min_height``."""
    from ..geo import enu_to_geodetic

    features = []
    for ob in prisms:
        rings = []
        for ring in [ob.footprint, *ob.holes]:
            xy = np.asarray(ring, float)
            if not np.array_equal(xy[0], xy[-1]):
                xy = np.vstack([xy, xy[:1]])
            lat, lon, _ = enu_to_geodetic(np.column_stack([xy, np.zeros(len(xy))]), home)
            rings.append(np.column_stack([lon, lat]).tolist())
        props: dict[str, float] = {"height": ob.z[1]}
        if ob.z[0] > 0:
            props["min_height"] = ob.z[0]
        features.append({"type": "Feature", "geometry": {"type": "Polygon", "coordinates": rings},
                         "properties": props})
    return json.dumps({"type": "FeatureCollection", "features": features}) + "\n"


def site_files(spec: "MissionSpec", path: Path) -> tuple[str, tuple[Path, str]]:
    """A site mission as two files: its YAML text for ``path``, which takes the buildings from
    ``STEM-buildings.geojson`` beside it, and that file (its path and text). The YAML keeps every other
    obstacle (no-fly zones, boxes) in ENU."""
    from ..spec import dump_mission

    prisms = [ob for ob in spec.obstacles if isinstance(ob, PrismSpec)]
    geojson = path.with_name(f"{path.stem}-buildings.geojson")
    rest = spec.model_copy(update={"obstacles": [ob for ob in spec.obstacles if not isinstance(ob, PrismSpec)],
                                   "obstacles_from": [GeoJsonSource(geojson=geojson.name)]})
    return dump_mission(rest), (geojson, buildings_geojson(prisms, spec.home))
