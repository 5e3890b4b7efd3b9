"""Scenario generators: missions beyond the paper's three maps, deterministic from a seed.

Each generator draws a map from ``numpy.random.default_rng(seed)`` and returns a validated ``MissionSpec``
whose start and goal are free and connected on its grid (checked with ``build_problem``; a draw that fails
is discarded and the next one from the same stream is tried, so the result still depends on the seed only).

- ``forest``: 30 x 30 x 8 m, step 0.5: 60-80 vertical cylinders (trees) of varied radius and height.
- ``urban``: 40 x 40 x 15 m, step 1: box blocks of varied heights on a street grid, plazas, dead ends.
- ``narrow``: 20 x 10 x 6 m, step 0.25: a wall across the map with one narrow passage (2-4 free cells).
- ``bugtrap``: 20 x 20 x 6 m, step 0.5: a full-height concave U whose opening faces the start, the goal
  behind its back: greedy moves lead into the cup.
- ``large``: 200 x 200 x 50 m, step 1 (about 2 M grid points): towers, blocks and three walls with gaps.
- ``city``: a site, 2 km x 2 km under a 120 m ceiling, step 1: some 1,000 buildings (prisms: blocks,
  L-shapes, courtyards, a few towers above the ceiling) on a street grid and two no-fly zones; start and goal
  in opposite corners. Only the site planner (``anyangle``) runs on it; its start and goal are checked free,
  not connected (the generator keeps every street open and most roofs below the ceiling).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from .errors import MissionFileError, PlanningError, UsageError
from .problem import build_problem
from .spec import MissionSpec
from .mission_file import parse_mission

HOME = {"lat_deg": 47.397742, "lon_deg": 8.545594, "alt_amsl_m": 488.0}
MAX_DRAWS = 50

Data = dict[str, Any]


def _r(x: float, nd: int = 2) -> float:
    return round(float(x), nd)


def _box(lo, hi) -> Data:
    return {"type": "box", "min": [_r(v) for v in lo], "max": [_r(v) for v in hi]}


def _cyl(cx: float, cy: float, radius: float, z0: float, z1: float) -> Data:
    return {"type": "cylinder", "center": [_r(cx), _r(cy)], "radius_m": _r(radius), "z": [_r(z0), _r(z1)]}


def _mission(name: str, seed: int, bounds, step: float, obstacles: list[Data], start, goal) -> Data:
    return {"name": f"{name}-{seed}", "home": dict(HOME),
            "bounds": {"min": [float(v) for v in bounds[0]], "max": [float(v) for v in bounds[1]]},
            "grid": {"step_m": step}, "safety_margin_m": 0.0, "obstacles": obstacles,
            "start": [_r(v) for v in start], "goal": [_r(v) for v in goal],
            "cost": {"k1": 1.0, "k2": 1.0, "k3": 80.0, "fuel": "length"},
            "planner": {"algorithm": "mgso", "population": 25, "iterations": 40, "seed": seed}}


def _far(p, q, d: float) -> bool:
    return float(np.hypot(p[0] - q[0], p[1] - q[1])) > d


def forest(rng: np.random.Generator, seed: int) -> Data:
    """Trees: 60-80 cylinders, radius 0.4-1.5 m, tops 3-8 m, kept 1 m clear of start and goal."""
    start = (1.0, _r(rng.uniform(1, 5)), 1.0)
    goal = (29.0, _r(rng.uniform(25, 29)), _r(rng.uniform(1, 3)))
    obstacles = []
    for _ in range(int(rng.integers(60, 81))):
        c = rng.uniform(2, 28, 2)
        rad = rng.uniform(0.4, 1.5)
        if _far(c, start, rad + 1.0) and _far(c, goal, rad + 1.0):
            obstacles.append(_cyl(c[0], c[1], rad, 0.0, rng.uniform(3.0, 8.0)))
    return _mission("forest", seed, ((0, 0, 0), (30, 30, 8)), 0.5, obstacles, start, goal)


def urban(rng: np.random.Generator, seed: int) -> Data:
    """Blocks 6 m wide on a 9 m street grid (streets 3 m), heights 3-14 m; ~15% of lots are plazas and ~30%
    of blocks extend over the next street in x or y (dead ends); the goal may sit at roof height."""
    block, period = 6.0, 9.0
    obstacles = []
    for i in range(4):
        for j in range(4):
            if rng.random() < 0.15:
                continue
            x0, y0 = 3.0 + i * period, 3.0 + j * period
            x1, y1 = x0 + block, y0 + block
            if rng.random() < 0.3:
                if rng.random() < 0.5 and i < 3:
                    x1 += period
                elif j < 3:
                    y1 += period
            obstacles.append(_box((x0, y0, 0.0), (x1, y1, float(rng.integers(3, 15)))))
    start = (1.0, float(rng.choice([1.0, 10.0, 19.0])), 1.0)
    goal = (38.0, float(rng.choice([20.0, 29.0, 38.0])), float(rng.integers(1, 13)))
    return _mission("urban", seed, ((0, 0, 0), (39, 39, 15)), 1.0, obstacles, start, goal)


def narrow(rng: np.random.Generator, seed: int) -> Data:
    """A wall at x 9.5-10.5 m over the whole section, with one hole 3-5 steps wide and high."""
    step = 0.25
    w, h = int(rng.integers(3, 6)) * step, int(rng.integers(3, 6)) * step
    y0 = int(rng.integers(4, int((10 - w) / step) - 3)) * step
    z0 = int(rng.integers(1, int((6 - h) / step) - 1)) * step
    x0, x1 = 9.5, 10.5
    obstacles = [_box((x0, 0, 0), (x1, y0, 6)), _box((x0, y0 + w, 0), (x1, 10, 6)),
                 _box((x0, y0, 0), (x1, y0 + w, z0)), _box((x0, y0, z0 + h), (x1, y0 + w, 6))]
    start = (1.0, _r(rng.uniform(1, 9)), _r(rng.uniform(0.5, 5.5)))
    goal = (19.0, _r(rng.uniform(1, 9)), _r(rng.uniform(0.5, 5.5)))
    return _mission("narrow", seed, ((0, 0, 0), (20, 10, 6)), step, obstacles, start, goal)


def bugtrap(rng: np.random.Generator, seed: int) -> Data:
    """A full-height U (back wall and two arms, 0.5 m thick) opening toward the start, the goal behind it."""
    yc = _r(rng.uniform(8, 12))
    half = _r(rng.uniform(3, 5))
    back = _r(rng.uniform(11, 13))
    depth = _r(rng.uniform(4, 6))
    t = 0.5
    obstacles = [_box((back, yc - half, 0), (back + t, yc + half, 6)),
                 _box((back - depth, yc - half, 0), (back + t, yc - half + t, 6)),
                 _box((back - depth, yc + half - t, 0), (back + t, yc + half, 6))]
    z = _r(rng.uniform(1, 5))
    start = (_r(rng.uniform(1, 3)), yc, z)
    goal = (_r(rng.uniform(16, 19)), _r(yc + rng.uniform(-1, 1)), z)
    return _mission("bugtrap", seed, ((0, 0, 0), (20, 20, 6)), 0.5, obstacles, start, goal)


def large(rng: np.random.Generator, seed: int) -> Data:
    """200 x 200 x 50 m at 1 m: ~150 towers (cylinders, half of them full height), ~80 blocks and three
    full-height walls across the map, each with two 8 m gaps placed at random."""
    start = (5.0, 5.0, 5.0)
    goal = (195.0, 195.0, _r(rng.uniform(5, 20)))
    obstacles = []
    for _ in range(150):
        c = rng.uniform(10, 190, 2)
        rad = rng.uniform(1.5, 6.0)
        top = 50.0 if rng.random() < 0.5 else rng.uniform(10, 50)
        if _far(c, start, rad + 3) and _far(c, goal, rad + 3):
            obstacles.append(_cyl(c[0], c[1], rad, 0.0, top))
    for _ in range(80):
        lo = rng.uniform(10, 180, 2)
        size = rng.uniform(4, 20, 2)
        hi = lo + size
        if _far((lo + hi) / 2, start, size.max() + 3) and _far((lo + hi) / 2, goal, size.max() + 3):
            obstacles.append(_box((lo[0], lo[1], 0), (hi[0], hi[1], rng.uniform(5, 45))))
    for wall_y in (_r(rng.uniform(40, 60)), _r(rng.uniform(90, 110)), _r(rng.uniform(140, 160))):
        gaps = np.sort(rng.uniform(10, 180, 2))
        edges = [0.0, gaps[0], gaps[0] + 8, gaps[1], gaps[1] + 8, 200.0]
        for a, b in zip(edges[0::2], edges[1::2]):
            if b > a:
                obstacles.append(_box((a, wall_y, 0), (b, wall_y + 2, 50)))
    return _mission("large", seed, ((0, 0, 0), (200, 200, 50)), 1.0, obstacles, start, goal)


def _rect(x0: float, y0: float, x1: float, y1: float) -> list[list[float]]:
    return [[_r(x0), _r(y0)], [_r(x1), _r(y0)], [_r(x1), _r(y1)], [_r(x0), _r(y1)]]


def _building(rng: np.random.Generator, x0: float, y0: float, x1: float, y1: float) -> Data:
    """A building on the lot [x0, x1] x [y0, y1]: a block, an L-shape or a courtyard block, set back 2-6 m."""
    inset = rng.uniform(2.0, 6.0, 4)
    x0, y0, x1, y1 = x0 + inset[0], y0 + inset[1], x1 - inset[2], y1 - inset[3]
    height = 150.0 + 70.0 * rng.random() if rng.random() < 0.02 else float(np.clip(rng.lognormal(math.log(18), 0.45),
                                                                                   5.0, 90.0))
    kind = rng.random()
    holes: list[list[list[float]]] = []
    w, h = x1 - x0, y1 - y0
    if kind < 0.15 and min(w, h) > 16:  # an L: the lot's corner cut away
        cx, cy = x0 + w * rng.uniform(0.4, 0.7), y0 + h * rng.uniform(0.4, 0.7)
        ring = [[_r(x0), _r(y0)], [_r(x1), _r(y0)], [_r(x1), _r(cy)], [_r(cx), _r(cy)], [_r(cx), _r(y1)],
                [_r(x0), _r(y1)]]
    elif kind < 0.3 and min(w, h) > 24:  # a courtyard block: open from above
        d = rng.uniform(7.0, 10.0)
        ring = _rect(x0, y0, x1, y1)
        holes = [_rect(x0 + d, y0 + d, x1 - d, y1 - d)]
    else:
        ring = _rect(x0, y0, x1, y1)
    return {"type": "prism", "footprint": ring, "holes": holes, "z": [0.0, _r(height)]}


def city(rng: np.random.Generator, seed: int, size_m: float = 2000.0) -> Data:
    """Blocks 90 m wide on a 110 m street grid (streets 20 m, one round the edge), 8 % of them parks, the
    others split into 1-3 x 1-3 lots with one building each; heights log-normal around 18 m (5-90 m), 2 %
    towers of 150-220 m above the 120 m ceiling; a no-fly circle and a no-fly hexagon away from the corners;
    start at 10 m in one corner's crossing, goal at 20 m in the opposite one."""
    street, period = 20.0, 110.0
    n = max(1, int((size_m - street) // period))
    extent = street + n * period
    obstacles: list[Data] = []
    for i in range(n):
        for j in range(n):
            if rng.random() < 0.08:
                continue  # a park
            bx, by = street + i * period, street + j * period
            nx, ny = int(rng.integers(1, 4)), int(rng.integers(1, 4))
            lot_x, lot_y = (period - street) / nx, (period - street) / ny
            for a in range(nx):
                for b in range(ny):
                    obstacles.append(_building(rng, bx + a * lot_x, by + b * lot_y, bx + (a + 1) * lot_x,
                                               by + (b + 1) * lot_y))
    start = (street / 2, street / 2, 10.0)
    goal = (extent - street / 2, extent - street / 2, 20.0)
    centre = rng.uniform(0.3, 0.7, 2) * extent
    obstacles.append({"type": "no_fly", "center": [_r(centre[0]), _r(centre[1])],
                      "radius_m": _r(rng.uniform(0.05, 0.08) * extent)})
    hexagon = rng.uniform(0.25, 0.75, 2) * extent
    angles = np.sort(rng.uniform(0, 2 * np.pi, 6))
    radius = rng.uniform(0.04, 0.07) * extent
    obstacles.append({"type": "no_fly", "polygon": [[_r(hexagon[0] + radius * math.cos(t)),
                                                     _r(hexagon[1] + radius * math.sin(t))] for t in angles]})
    data = _mission("city", seed, ((0, 0, 0), (extent, extent, 120.0)), 1.0, obstacles, start, goal)
    data.update(safety_margin_m=1.0, altitude={"min_height_m": 5.0, "max_height_m": 120.0},
                planner={"algorithm": "anyangle", "seed": seed},
                vehicle={"cruise_speed_m_s": 10.0, "max_speed_m_s": 12.0, "max_accel_m_s2": 3.0,
                         "max_jerk_m_s3": 4.0, "acceptance_radius_m": 2.0})
    return data


SCENARIOS: dict[str, Callable[[np.random.Generator, int], Data]] = {
    "forest": forest, "urban": urban, "narrow": narrow, "bugtrap": bugtrap, "large": large,
}
#: generated sites: only the site planner runs on them (not in SCENARIOS, which every planner runs on)
SITES: dict[str, Callable[[np.random.Generator, int], Data]] = {"city": city}


def generate(name: str, seed: int = 0) -> MissionSpec:
    """The scenario ``name`` for ``seed``: a valid mission whose start and goal are free and connected."""
    try:
        make = {**SCENARIOS, **SITES}[name]
    except KeyError:
        raise UsageError(f"unknown scenario {name!r} (known: {', '.join([*SCENARIOS, *SITES])})") from None
    if seed < 0:
        raise UsageError("scenario seed must be >= 0")
    rng = np.random.default_rng(seed)
    last = ""
    for _ in range(MAX_DRAWS):
        data = make(rng, seed)
        try:
            spec = parse_mission(data, f"scenario {name}")
            if spec.is_site:
                from .sites.problem import build_site_problem

                build_site_problem(spec)
            else:
                build_problem(spec)
        except (MissionFileError, PlanningError) as exc:
            last = str(exc)
            continue
        return spec
    raise PlanningError(f"scenario {name} seed {seed}: no valid draw in {MAX_DRAWS} tries ({last})")
