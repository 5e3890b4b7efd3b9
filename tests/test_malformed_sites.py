"""Malformed site inputs through ``uavgso plan``: every one is exit 2 with one line naming the file and the
feature (or the key), without a traceback or a hang.

Each case is one mutation of the sample site (``uavgso.sites.testing``: buildings and a no-fly zone as
GeoJSON, a ``.plan`` geofence, the mission flying across them), made here; the base itself plans (exit 0).
The command runs in-process on a worker thread with a deadline (the harness of test_malformed_missions.py),
so a hang fails the test.
"""

from __future__ import annotations

import copy
import json
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from test_malformed_missions import one_error_line, run_bounded  # the same harness: one line, a deadline

from uavgso.mission.planfile import plan_to_json
from uavgso.sites.testing import buildings_doc, fence_plan, latlon, mission_doc, write_sample_site

@dataclass(frozen=True)
class Case:
    id: str
    expect: tuple[str, ...]  # what the one error line must contain (the file's name and the feature)
    files: Callable[[], dict[str, Any]]  # keyword arguments of write_sample_site
    args: tuple[str, ...] = ()
    special: str | None = None  # "missing", "dir": the buildings file is not a regular file


def buildings(mutate: Callable[[dict[str, Any]], Any]) -> Callable[[], dict[str, Any]]:
    def files() -> dict[str, Any]:
        doc = buildings_doc()
        replaced = mutate(doc)
        return {"buildings": replaced if replaced is not None else doc}
    return files


def mission(mutate: Callable[[dict[str, Any]], Any]) -> Callable[[], dict[str, Any]]:
    def files() -> dict[str, Any]:
        doc = copy.deepcopy(mission_doc())
        mutate(doc)
        return {"mission": doc}
    return files


def plan(mutate: Callable[[dict[str, Any]], Any]) -> Callable[[], dict[str, Any]]:
    def files() -> dict[str, Any]:
        doc = json.loads(plan_to_json(fence_plan()))
        replaced = mutate(doc)
        return {"plan": replaced if isinstance(replaced, str) else json.dumps(doc)}
    return files


def geometry(doc: dict[str, Any], k: int = 0) -> dict[str, Any]:
    return doc["features"][k]["geometry"]


def ring(doc: dict[str, Any], k: int = 0) -> list[list[float]]:
    return geometry(doc, k)["coordinates"][0]


def props(doc: dict[str, Any], k: int = 0) -> dict[str, Any]:
    return doc["features"][k]["properties"]


def setitem(obj: Any, key: Any, value: Any) -> None:
    obj[key] = value


def bow_tie(doc: dict[str, Any]) -> None:
    r = ring(doc)
    r[1], r[2] = r[2], r[1]


def hole_outside(doc: dict[str, Any]) -> None:
    far = [[lon + 0.01, lat] for lon, lat in ring(doc, 0)]
    geometry(doc, 0)["coordinates"].append(far[::-1])


def fence_polygon(doc: dict[str, Any]) -> list[list[float]]:
    return doc["geoFence"]["polygons"][0]["polygon"]


def inside_low_block() -> dict[str, float]:
    lat, lon = latlon(50.0, 0.0)
    return {"lat_deg": lat, "lon_deg": lon, "height_m": 10.0}


def inside_fence_circle() -> dict[str, float]:
    lat, lon = latlon(70.0, 45.0)
    return {"lat_deg": lat, "lon_deg": lon, "height_m": 12.0}


def outside_inclusion() -> dict[str, float]:
    lat, lon = latlon(0.0, 90.0)
    return {"lat_deg": lat, "lon_deg": lon, "height_m": 10.0}


def inline(obstacle: dict[str, Any]) -> Callable[[dict[str, Any]], None]:
    return lambda d: d.setdefault("obstacles", []).append(obstacle)


CASES = [
    # GeoJSON: the file and the feature
    Case("geojson-not-json", ("buildings.geojson", "not GeoJSON", "not valid JSON"), buildings(lambda d: "{")),
    Case("geojson-bare-nan", ("buildings.geojson", "NaN"), buildings(lambda d: '{"type": NaN}')),
    Case("geojson-array", ("buildings.geojson", "not GeoJSON"), buildings(lambda d: "[]")),
    Case("geojson-topology", ("buildings.geojson", "Topology"), buildings(lambda d: setitem(d, "type", "Topology"))),
    Case("geojson-no-features", ("buildings.geojson", "features"), buildings(lambda d: d.pop("features") and None)),
    Case("geojson-empty", ("buildings.geojson", "no features"), buildings(lambda d: setitem(d, "features", []))),
    Case("geojson-not-a-feature", ("buildings.geojson", "features[1] (tower-1)", "not a GeoJSON Feature"),
         buildings(lambda d: setitem(d["features"][1], "type", "Geometry"))),
    Case("geojson-null-geometry", ("buildings.geojson", "features[0] (low-1)", "no geometry"),
         buildings(lambda d: setitem(d["features"][0], "geometry", None))),
    Case("geojson-point", ("buildings.geojson", "features[0]", "\"Point\" is not a Polygon"),
         buildings(lambda d: setitem(d["features"][0], "geometry", {"type": "Point", "coordinates": [13.4, 52.5]}))),
    Case("geojson-linestring", ("buildings.geojson", "features[1]", "LineString"),
         buildings(lambda d: setitem(geometry(d, 1), "type", "LineString"))),
    Case("geojson-unclosed-ring", ("buildings.geojson", "features[0] (low-1) ring 0", "not closed"),
         buildings(lambda d: ring(d).pop() and None)),
    Case("geojson-three-positions", ("buildings.geojson", "features[0]", "at least 4 positions"),
         buildings(lambda d: setitem(geometry(d), "coordinates", [ring(d)[:2] + ring(d)[:1]]))),
    Case("geojson-position-one-number", ("buildings.geojson", "features[0] (low-1) ring 0[2]", "[lon, lat]"),
         buildings(lambda d: setitem(ring(d), 2, [13.4]))),
    Case("geojson-longitude-200", ("buildings.geojson", "features[1]", "longitude 200"),
         buildings(lambda d: setitem(ring(d, 1)[1], 0, 200.0))),
    Case("geojson-latitude-minus-95", ("buildings.geojson", "features[1]", "latitude -95"),
         buildings(lambda d: setitem(ring(d, 1)[2], 1, -95.0))),
    Case("geojson-coordinate-string", ("buildings.geojson", "features[0]", "not a finite number"),
         buildings(lambda d: setitem(ring(d)[1], 0, "13.4"))),
    Case("geojson-self-intersection", ("buildings.geojson", "features[0] (low-1)", "Self-intersection"),
         buildings(bow_tie)),
    Case("geojson-hole-outside", ("buildings.geojson", "features[0]", "not a valid polygon"),
         buildings(hole_outside)),
    Case("geojson-multipolygon-empty", ("buildings.geojson", "features[3] (pair-1)", "MultiPolygon"),
         buildings(lambda d: setitem(geometry(d, 3), "coordinates", []))),
    Case("geojson-height-text", ("buildings.geojson", "features[0] (low-1)", "'height'", "tall"),
         buildings(lambda d: setitem(props(d), "height", "tall"))),
    Case("geojson-height-negative", ("buildings.geojson", "features[0]", "'height'"),
         buildings(lambda d: setitem(props(d), "height", -5))),
    Case("geojson-height-feet", ("buildings.geojson", "features[1] (tower-1)", "100 ft"),
         buildings(lambda d: setitem(props(d, 1), "height", "100 ft"))),
    Case("geojson-no-height", ("buildings.geojson", "features[0] (low-1)", "no height", "default_height_m"),
         buildings(lambda d: props(d).pop("height") and None)),
    Case("geojson-levels-text", ("buildings.geojson", "features[2] (court-1)", "'building:levels'"),
         buildings(lambda d: setitem(props(d, 2), "building:levels", "many"))),
    Case("geojson-min-height-above", ("buildings.geojson", "features[0]", "not above its min height"),
         buildings(lambda d: setitem(props(d), "min_height", 20))),
    Case("geojson-far-from-home", ("buildings.geojson", "km from home"),
         buildings(lambda d: [p.__setitem__(0, p[0] + 5.0) for p in ring(d, 1)] and None)),
    Case("geojson-nested-deep", ("buildings.geojson", "nested too deeply"), buildings(lambda d: "[" * 100_000)),
    Case("geojson-not-utf8", ("buildings.geojson", "not UTF-8"), lambda: {"buildings": "\udcff"}),
    Case("geojson-missing", ("buildings.geojson", "No such file"), lambda: {}, special="missing"),
    Case("geojson-directory", ("buildings.geojson", "a directory"), lambda: {}, special="dir"),
    Case("nofly-geojson-point", ("nofly.geojson", "features[0] (zone-1)", "Point"),
         lambda: {"nofly": {"type": "FeatureCollection", "features": [
             {"type": "Feature", "id": "zone-1", "geometry": {"type": "Point", "coordinates": [13.4, 52.5]}}]}}),
    # the .plan geofence
    Case("plan-not-json", ("site.plan", "not valid JSON"), plan(lambda d: "{")),
    Case("plan-fence-latitude-300", ("site.plan", "geoFence.polygons[0].polygon[1]", "latitude 300"),
         plan(lambda d: setitem(fence_polygon(d)[1], 0, 300.0))),
    Case("plan-fence-self-intersection", ("site.plan", "geoFence.polygons[0]", "Self-intersection"),
         plan(lambda d: fence_polygon(d).__setitem__(slice(1, 3), fence_polygon(d)[2:0:-1]))),
    Case("plan-fence-empty", ("site.plan", "no polygon and no circle"),
         plan(lambda d: d["geoFence"].update(polygons=[], circles=[]))),
    Case("plan-fence-circle-radius", ("site.plan", "circle radius"),
         plan(lambda d: setitem(d["geoFence"]["circles"][0]["circle"], "radius", -5.0))),
    # the mission file's site keys, and the query against the site
    Case("start-inside-building", ("start", "inside buildings.geojson features[0] (low-1)"),
         mission(lambda d: setitem(d, "start", inside_low_block()))),
    Case("goal-inside-fence-circle", ("goal", "inside site.plan geoFence.circles[0]"),
         mission(lambda d: setitem(d, "goal", inside_fence_circle()))),
    Case("start-outside-inclusion", ("start", "outside the inclusion fence of site.plan"),
         mission(lambda d: setitem(d, "start", outside_inclusion()))),
    Case("start-latitude-95", ("start.geodetic.lat_deg",), mission(lambda d: setitem(d["start"], "lat_deg", 95.0))),
    Case("goal-above-band", ("goal", "outside the altitude band [5, 60]"),
         mission(lambda d: setitem(d["goal"], "height_m", 80.0))),
    Case("altitude-inverted", ("altitude", "must be > min_height_m"),
         mission(lambda d: setitem(d, "altitude", {"min_height_m": 50, "max_height_m": 10}))),
    Case("bounds-word", ("bounds",), mission(lambda d: setitem(d, "bounds", "automatic"))),
    Case("source-unknown", ("obstacles_from.0", "give {geojson: FILE"),
         mission(lambda d: setitem(d["obstacles_from"], 0, {"csv": "buildings.csv"}))),
    Case("source-kind", ("obstacles_from.0.geojson.kind",),
         mission(lambda d: setitem(d["obstacles_from"][0], "kind", "tower"))),
    Case("source-typo", ("obstacles_from.0.geojson.height_propery",),
         mission(lambda d: setitem(d["obstacles_from"][0], "height_propery", "h"))),
    Case("inline-prism-self-intersection", ("obstacles.0", "Self-intersection"),
         mission(inline({"type": "prism", "footprint": [[0, 60], [10, 70], [10, 60], [0, 70]], "z": [0, 5]}))),
    Case("inline-prism-upside-down", ("obstacles.0", "top > bottom"),
         mission(inline({"type": "prism", "footprint": [[0, 60], [10, 60], [10, 70]], "z": [5, 5]}))),
    Case("inline-no-fly-both", ("obstacles.0", "give polygon"),
         mission(inline({"type": "no_fly", "polygon": [[0, 60], [10, 60], [10, 70]], "center": [5, 5],
                         "radius_m": 3}))),
    Case("dense-planner-on-site", ("planner mgso cannot run on a site", "anyangle"), lambda: {},
         args=("--planner", "mgso")),
    Case("threats-on-site", ("does not weigh threat areas",),
         mission(inline({"type": "threat", "center": [0, 60], "radius_m": 5}))),
    Case("memory-guard", ("max_memory_mb",), mission(lambda d: setitem(d["grid"], "step_m", 0.02))),
]


def materialise(case: Case, directory: Path) -> Path:
    files = case.files()
    if files.get("buildings") == "\udcff":  # not UTF-8: written as raw bytes below
        files.pop("buildings")
        path = write_sample_site(directory, **files)
        (directory / "buildings.geojson").write_bytes(b'{"type": "\xff"}')
        return path
    path = write_sample_site(directory, **files)
    target = directory / "buildings.geojson"
    if case.special in ("missing", "dir"):
        os.remove(target)
        if case.special == "dir":
            target.mkdir()
    return path


def test_there_are_at_least_30_cases_with_unique_ids():
    assert len(CASES) >= 30
    assert len({case.id for case in CASES}) == len(CASES)


def test_the_base_site_plans(tmp_path, capsys):
    done = run_bounded(capsys, "plan", str(write_sample_site(tmp_path)))
    assert done.code == 0, done.err
    assert "anyangle" in done.out


@pytest.mark.parametrize("case", CASES, ids=lambda case: case.id)
def test_plan_refuses_with_one_line_naming_the_file_and_feature(case, tmp_path, capsys):
    path = materialise(case, tmp_path)
    capsys.readouterr()
    done = run_bounded(capsys, "plan", str(path), *case.args)
    assert done.code == 2, done.err
    line = one_error_line(done.err)
    for part in case.expect:
        assert part in line, line
    assert done.out == ""
