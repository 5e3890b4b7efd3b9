"""Sites: GeoJSON buildings and no-fly zones, .plan fences, geodetic points, auto bounds and the altitude band
read into ENU obstacles; prisms tested exactly (the compiled kernels against shapely's reference); the site
planner's route on the sample site and on the shipped Berlin extract."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from uavgso.collide import Obstacles
from uavgso.errors import UsageError
from uavgso.geo import geodetic_to_enu
from uavgso.geometry import World
from uavgso.pipeline import problem_for, run_pipeline
from uavgso.sites.geojson import site_files
from uavgso.sites.prisms import Prism
from uavgso.sites.resolve import AUTO_PADDING_M
from uavgso.sites.testing import CEILING_M, GOAL_ENU, HOME, START_ENU, buildings_doc, mission_doc, write_sample_site
from uavgso.spec import Bounds, NoFlySpec, PrismSpec
from uavgso.mission_file import load_mission, parse_mission

MISSIONS = Path(__file__).resolve().parent.parent / "missions"


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    return load_mission(write_sample_site(tmp_path_factory.mktemp("site")))


def by_source(spec, text):
    return [ob for ob in spec.obstacles if ob.source and text in ob.source]


def test_geojson_heights_from_numbers_strings_levels_and_multipolygons(site):
    (low,) = by_source(site, "(low-1)")
    (tower,) = by_source(site, "(tower-1)")
    (court,) = by_source(site, "(court-1)")
    pair = by_source(site, "(pair-1)")
    assert low.z == (0.0, 15.0) and tower.z == (0.0, 100.0)  # 15, and the string "100 m"
    assert court.z == (0.0, 12.0) and len(court.holes) == 1  # 4 levels of 3 m, a courtyard
    assert [p.z for p in pair] == [(0.0, 8.0), (0.0, 8.0)]  # one prism per part
    xy = np.array(low.footprint)
    assert np.allclose(xy.min(axis=0), [40, -15], atol=1e-6) and np.allclose(xy.max(axis=0), [60, 15], atol=1e-6)


def test_geojson_min_height_and_default_height(tmp_path):
    doc = buildings_doc()
    doc["features"][0]["properties"] = {"min_height": "4 m", "height": "9.5"}
    doc["features"][1]["properties"] = {}
    data = mission_doc()
    data["obstacles_from"][0]["default_height_m"] = 30.0
    spec = load_mission(write_sample_site(tmp_path, buildings=doc, mission=data))
    assert by_source(spec, "(low-1)")[0].z == (4.0, 9.5)
    assert by_source(spec, "(tower-1)")[0].z == (0.0, 30.0)


def test_no_fly_zones_from_geojson_and_plan_fence(site):
    zones = [ob for ob in site.obstacles if isinstance(ob, NoFlySpec)]
    kinds = sorted((ob.source or "").split()[0] for ob in zones)
    assert kinds == ["nofly.geojson", "outside", "site.plan"]
    (circle,) = [z for z in zones if z.center is not None]
    # (a .plan holds degE7: about a centimetre)
    assert np.allclose(circle.center, [70, 45], atol=0.02) and circle.radius_m == pytest.approx(10.0)
    world = World.from_spec(site)
    assert world.inside_inflated(np.array([[70.0, 45.0, 50.0], [160.0, 30.0, 55.0], [70, 45, -500],
                                           [160, 30, 9000]])).all()  # at every height


def test_inclusion_fence_bounds_the_map_and_the_rest_is_no_fly(site):
    assert site.bounds.min[:2] == pytest.approx((-30, -80), abs=0.02)  # the fence's degE7
    assert site.bounds.max[:2] == pytest.approx((230, 95), abs=0.02)
    assert (site.bounds.min[2], site.bounds.max[2]) == (5.0, CEILING_M)  # the altitude band
    world = World.from_spec(site)
    inside_box_outside_fence = np.array([[220.0, 90.0, 20.0]])  # north of the pentagon's sloping edge
    assert world.in_bounds(inside_box_outside_fence)[0] and not world.points_free(inside_box_outside_fence)[0]
    assert world.points_free(np.array([[100.0, 60.0, 20.0]]))[0]


def test_geodetic_points_become_enu_and_enu_lists_still_work(site, tmp_path):
    assert np.allclose(site.start, START_ENU, atol=1e-6) and np.allclose(site.goal, GOAL_ENU, atol=1e-6)
    data = mission_doc()
    lat, lon = data["start"]["lat_deg"], data["start"]["lon_deg"]
    assert np.allclose(geodetic_to_enu(lat, lon, 0.0, HOME)[0, :2], START_ENU[:2], atol=1e-6)
    data["start"], data["goal"] = list(START_ENU), list(GOAL_ENU)
    spec = load_mission(write_sample_site(tmp_path, mission=data))
    assert spec.start == START_ENU and spec.goal == GOAL_ENU and spec.obstacles == site.obstacles


def test_auto_bounds_pad_the_data_and_explicit_bounds_meet_the_band(tmp_path):
    data = mission_doc()
    data["obstacles_from"] = data["obstacles_from"][:1]  # buildings only: no inclusion fence
    data.pop("altitude")
    spec = load_mission(write_sample_site(tmp_path, mission=data))
    xy = np.concatenate([np.array(ob.footprint) for ob in spec.obstacles] + [np.array([START_ENU[:2], GOAL_ENU[:2]])])
    assert np.allclose(spec.bounds.min[:2], xy.min(axis=0) - AUTO_PADDING_M)
    assert np.allclose(spec.bounds.max[:2], xy.max(axis=0) + AUTO_PADDING_M)
    assert spec.bounds.min[2] == 0.0 and spec.bounds.max[2] == 110.0  # 10 m above the 100 m tower
    data["bounds"] = {"min": [-50, -100, 0], "max": [250, 100, 200]}
    data["altitude"] = {"min_height_m": 5, "max_height_m": 90}
    spec = load_mission(write_sample_site(tmp_path, mission=data))
    assert spec.bounds == Bounds(min=(-50, -100, 5), max=(250, 100, 90))


def test_a_resolved_site_dumps_to_a_plain_enu_mission(site):
    assert site.is_site and site.obstacles_from == [] and site.planner.algorithm == "anyangle"
    again = parse_mission(site.model_dump(mode="json"))
    assert again.obstacles == site.obstacles and again.bounds == site.bounds


def test_paper_maps_are_not_sites_and_keep_their_solids():
    spec = load_mission(MISSIONS / "map1.yaml")
    assert not spec.is_site and spec.planner.algorithm == "mgso"
    assert all(type(s).__name__ in ("Box", "Cylinder") for s in World.from_spec(spec).solids)


def test_dense_planners_refuse_sites(site):
    with pytest.raises(UsageError, match="cannot run on a site"):
        problem_for(site, "optimal")


# -------------------------------------------------------------------------------------- exact prism tests

def l_prism(margin: float = 0.0) -> tuple[World, Prism]:
    spec = parse_mission({"name": "l", "home": {"lat_deg": 0, "lon_deg": 0}, "bounds": {"min": [0, 0, 0],
                          "max": [20, 20, 10]}, "grid": {"step_m": 1}, "safety_margin_m": margin,
                          "start": [1, 1, 1], "goal": [19, 19, 1],
                          "obstacles": [{"type": "prism", "footprint": [[5, 5], [15, 5], [15, 8], [8, 8], [8, 15], [5, 15]],
                                         "holes": [], "z": [0, 6]},
                                        {"type": "prism", "footprint": [[10, 10], [18, 10], [18, 18], [10, 18]],
                                         "holes": [[[12, 12], [16, 12], [16, 16], [12, 16]]], "z": [2, 9]}]})
    world = World.from_spec(spec)
    return world, world.inflated[0]


def test_prism_reference_tests_are_exact_on_an_l_shape():
    world, prism = l_prism()
    assert prism.contains(np.array([[6, 6, 3], [15, 8, 6], [10, 10, 3], [6, 6, 6.5]])).tolist() == [True, True, False,
                                                                                                 False]
    a = np.array([[0, 10, 3], [10, 0, 3], [9, 9, 3], [0, 0, 7], [8, 20, 3], [8.5, 20, 3]], float)
    b = np.array([[20, 10, 3], [10, 20, 3], [20, 9, 3], [20, 20, 7], [8, 9, 3], [8.5, 8.5, 3]], float)
    # across the leg; across the foot; along the notch; above it; along the leg's face x = 8 (touching is a
    # hit); into the notch's corner without touching
    assert prism.segments_hit(a, b).tolist() == [True, True, False, False, True, False]
    assert prism.distance(np.array([[10, 10, 3], [6, 6, 8], [16, 9, 7]])) == pytest.approx([2.0, 2.0, np.sqrt(3)])
    court = world.inflated[1]
    assert not court.segments_hit(np.array([[14, 14, 20.0]]), np.array([[14, 14, 3.0]]))[0]  # down into the courtyard
    assert court.segments_hit(np.array([[14, 14, 3.0]]), np.array([[19, 14, 3.0]]))[0]  # and out through the wall


def test_inflated_prisms_contain_every_point_within_the_margin():
    world, prism = l_prism(margin=0.5)
    rng = np.random.default_rng(1)
    p = rng.uniform([0, 0, -1], [20, 20, 8], (4000, 3))
    raw = world.solids[0]
    near = raw.distance(p) <= 0.5 - 1e-9
    assert np.all(prism.contains(p[near]))


@pytest.mark.parametrize("margin", [0.0, 0.3])
def test_compiled_kernels_agree_with_the_reference(margin):
    world, _ = l_prism(margin)
    rng = np.random.default_rng(7)
    a = rng.uniform([0, 0, 0], [20, 20, 10], (20000, 3))
    b = np.clip(a + rng.normal(0, 4, a.shape), [0, 0, 0], [20, 20, 10])
    fast = Obstacles.from_world(world).segments_free(a, b)
    ref = world.segments_free(a, b)
    assert not np.any(fast & ~ref)  # what the kernels call free is free
    assert np.mean(fast == ref) > 0.999
    raw = Obstacles.from_world(world, raw=True)
    assert np.allclose(raw.distance(a[:2000]), world.clearance(a[:2000]), atol=1e-9)


# ------------------------------------------------------------------------------------------ the planner

def test_the_site_planner_goes_round_the_tower_and_flies_the_band(site):
    out = run_pipeline(site)
    wp, world = out.waypoints, out.problem.world
    assert out.result.planner == "anyangle" and out.result.reached
    assert np.allclose(wp[0], START_ENU) and np.allclose(wp[-1], GOAL_ENU) and world.path_free(wp)
    assert np.all((wp[:, 2] >= 5.0) & (wp[:, 2] <= CEILING_M))
    # the shortest way in the plane round the tower (x 100-115, |y| <= 40, above the ceiling) inflated by 1 m:
    # to one corner of its face, along it, on from the other corner
    around = float(np.hypot(99, 41) + 17 + np.hypot(84, 41))
    assert around <= out.flight.length_m <= 1.01 * around
    rep = out.trajectory.report
    assert rep.within_limits and rep.min_clearance_m > 1.0  # the safety margin, and a little standoff
    assert out.result.params["levels"][-1]["step_m"] == 1.0


def test_berlin_flies_over_the_roofs_nearly_straight():
    spec = load_mission(MISSIONS / "sites" / "berlin.yaml")
    assert spec.is_site and sum(isinstance(ob, PrismSpec) for ob in spec.obstacles) == 466
    out = run_pipeline(spec)
    straight = float(np.linalg.norm(np.subtract(spec.goal, spec.start)))
    assert out.flight.length_m <= 1.01 * straight  # over buildings of at most 22 m, under the 120 m ceiling
    assert out.problem.world.path_free(out.waypoints) and out.trajectory.report.within_limits
    assert max(out.waypoints[:, 2]) > 23.0  # it climbed over the roofs (22 m + 1 m margin)


def test_site_files_round_trip(site, tmp_path):
    text, (geojson, body) = site_files(site, tmp_path / "copy.yaml")
    geojson.write_text(body)
    (tmp_path / "copy.yaml").write_text(text)
    again = load_mission(tmp_path / "copy.yaml")
    prisms = [ob for ob in site.obstacles if isinstance(ob, PrismSpec)]
    back = [ob for ob in again.obstacles if isinstance(ob, PrismSpec)]
    assert len(back) == len(prisms)
    for p, q in zip(prisms, back):
        assert np.allclose(np.array(p.footprint), np.array(q.footprint)[:len(p.footprint)], atol=1e-6)
        assert p.z == q.z


def test_scenario_city_is_seeded_and_km_scale():
    from uavgso.scenarios import city

    a, b = city(np.random.default_rng(3), 3, size_m=600.0), city(np.random.default_rng(3), 3, size_m=600.0)
    assert a == b and a != city(np.random.default_rng(4), 4, size_m=600.0)
    big = city(np.random.default_rng(0), 0)
    prisms = [ob for ob in big["obstacles"] if ob["type"] == "prism"]
    assert 900 <= len(prisms) <= 1300 and big["bounds"]["max"][:2] == [2000.0, 2000.0]
    assert any(ob["z"][1] > 120 for ob in prisms) and sum(ob["type"] == "no_fly" for ob in big["obstacles"]) == 2


def test_scenario_city_writes_its_buildings_beside_the_mission(tmp_path):
    from uavgso.cli.main import main

    assert main(["scenario", "city", "--seed", "1", "-o", str(tmp_path / "city.yaml")]) == 0
    assert (tmp_path / "city-buildings.geojson").is_file()
    spec = load_mission(tmp_path / "city.yaml")
    assert spec.is_site and spec.planner.algorithm == "anyangle"
    assert sum(isinstance(ob, PrismSpec) for ob in spec.obstacles) > 900


def test_a_zone_with_holes_is_fenced_by_pieces_without_any():
    from shapely import union_all
    from shapely.geometry import Polygon, box

    from uavgso.sites.fence import without_holes

    zone = box(0, 0, 100, 60).difference(Polygon([(10, 10), (40, 50), (30, 20)])).difference(box(60, 20, 90, 40))
    pieces = without_holes(zone)
    assert len(zone.interiors) == 2 and all(not p.interiors for p in pieces)
    union = union_all(pieces)
    assert union.symmetric_difference(zone).area < 1e-9 and sum(p.area for p in pieces) == pytest.approx(zone.area)


def test_export_fences_the_no_fly_zones(site, tmp_path):
    from uavgso.cli.main import main
    from uavgso.mission.planfile import read_plan

    out = tmp_path / "site.plan"
    assert main(["export", str(write_sample_site(tmp_path / "in")), "-o", str(out)]) == 0
    fence = json.loads(out.read_text())["geoFence"]
    inclusion = [p for p in fence["polygons"] if p["inclusion"]]
    assert len(inclusion) == 1 and len(inclusion[0]["polygon"]) == 4  # the bounds
    assert len([p for p in fence["polygons"] if not p["inclusion"]]) >= 3  # the zone, the outside in pieces
    (circle,) = fence["circles"]
    assert not circle["inclusion"] and circle["circle"]["radius"] == pytest.approx(10.0)
    assert len(read_plan(out).fence) == sum(len(p["polygon"]) for p in fence["polygons"]) + 1  # it reads back


def test_plot_draws_a_site_top_view_with_lon_lat_axes(site, tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    from uavgso.plot import save_figure
    from uavgso.sites.plot import site_figure

    fig = site_figure(run_pipeline(site))
    axes = fig.axes + [child for ax in fig.axes for child in ax.child_axes]  # the secondary axes are children
    labels = {ax.get_xlabel() for ax in axes} | {ax.get_ylabel() for ax in axes}
    assert {"x east [m]", "longitude [deg] (along y = 0)", "latitude [deg] (along x = 0)"} <= labels
    assert save_figure(fig, tmp_path / "site.png").stat().st_size > 20_000


def test_a_passage_narrower_than_the_coarse_step_is_found_at_half_the_step():
    from shapely.geometry import Polygon, box

    # a full-height wall across the map with one bending corridor, 1.6 m wide (1.2 m free of the margin):
    # no point of the 2 m coarse grid lies in it, and no line of sight runs through its bend
    corridor = Polygon([(125, 100), (150.5, 100), (150.5, 120), (175, 120), (175, 121.6), (148.9, 121.6),
                        (148.9, 101.6), (125, 101.6)])
    wall = box(130, 0, 170, 300).difference(corridor)  # two pieces, south and north of the corridor
    spec = parse_mission({"name": "corridor", "home": {"lat_deg": 0, "lon_deg": 0},
                          "bounds": {"min": [0, 0, 0], "max": [300, 300, 30]}, "grid": {"step_m": 1},
                          "safety_margin_m": 0.2, "start": [100, 100.8, 10], "goal": [200, 120.8, 10],
                          "obstacles": [{"type": "no_fly", "polygon": list(map(list, part.exterior.coords))}
                                        for part in wall.geoms],
                          "flight": {"standoff_m": 0.0}})
    out = run_pipeline(spec)
    steps = [lv["step_m"] for lv in out.result.params["levels"]]
    assert steps == [2.0, 1.0]  # the coarse search failed at 2 m and found the corridor at 1 m
    assert out.problem.world.path_free(out.waypoints)
    assert np.allclose(out.waypoints[[0, -1]], [spec.start, spec.goal])


def test_the_site_planner_takes_a_termination_like_every_planner(site):
    """One deterministic search: it runs to the end whatever the time budget, and not at all once cancelled."""
    import threading

    from uavgso.errors import PlanningError
    from uavgso.pipeline import solve
    from uavgso.planners.base import Termination

    problem = problem_for(site)
    done = solve(site, "anyangle", problem=problem, until=Termination(time_s=0.0))
    assert done.reached and done.history == (done.cost.total,)
    cancel = threading.Event()
    cancel.set()
    with pytest.raises(PlanningError, match="cancelled"):
        solve(site, "anyangle", problem=problem, until=Termination(cancel=cancel))
