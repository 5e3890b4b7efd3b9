"""The figure of a planned site: a top view in metres with longitude/latitude on the opposite axes, and the
flight's height along its way under the altitude band.

Top view: building footprints filled by height (a courtyard shows as a hole; buildings above the ceiling,
which the plan must go round, outlined in black), no-fly zones hatched red (the map outside a ``.plan``
inclusion fence too), the planner's route dashed, the flight path's waypoints, the trajectory, start and goal.
The longitude axis is read along y = 0 and the latitude axis along x = 0 (pymap3d, the plan's ENU frame
around home): over a few kilometres the other's offset is far below a tick.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..geo import enu_to_geodetic, geodetic_to_enu
from ..plot import STYLE, Style, _new_figure, plan_title, sample_trajectory
from .prisms import Prism

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from ..pipeline import PipelineResult


def _path(polygon):
    """A matplotlib path of a polygon with its holes."""
    from matplotlib.path import Path

    rings = [np.asarray(polygon.exterior.coords)[:, :2]] + [np.asarray(r.coords)[:, :2] for r in polygon.interiors]
    return Path.make_compound_path(*(Path(r, closed=True) for r in rings))


def _lonlat_axes(ax, home) -> None:
    def flat(f):
        def g(v):
            v = np.asarray(v, float)
            return f(v.ravel()).reshape(v.shape)
        return g

    def x_to_lon(x):
        return enu_to_geodetic(np.column_stack([x, np.zeros_like(x), np.zeros_like(x)]), home)[1]

    def lon_to_x(lon):
        return geodetic_to_enu(np.full_like(lon, home.lat_deg), lon, 0.0, home)[:, 0]

    def y_to_lat(y):
        return enu_to_geodetic(np.column_stack([np.zeros_like(y), y, np.zeros_like(y)]), home)[0]

    def lat_to_y(lat):
        return geodetic_to_enu(lat, np.full_like(lat, home.lon_deg), 0.0, home)[:, 1]

    from matplotlib.ticker import ScalarFormatter

    lon = ax.secondary_xaxis("top", functions=(flat(x_to_lon), flat(lon_to_x)))
    lat = ax.secondary_yaxis("right", functions=(flat(y_to_lat), flat(lat_to_y)))
    lon.set_xlabel("longitude [deg] (along y = 0)")
    lat.set_ylabel("latitude [deg] (along x = 0)")
    for axis in (lon.xaxis, lat.yaxis):
        axis.set_major_formatter(ScalarFormatter(useOffset=False))


def site_figure(out: "PipelineResult", style: Style = STYLE) -> "Figure":
    """The figure of one planned site mission (module docstring)."""
    from matplotlib.collections import PatchCollection
    from matplotlib.lines import Line2D
    from matplotlib.patches import Circle, Patch, PathPatch

    world, spec = out.problem.world, out.spec
    samples = sample_trajectory(out)
    ceiling = float(world.bounds_hi[2])
    size = world.bounds_hi[:2] - world.bounds_lo[:2]
    aspect = float(np.clip(size[1] / max(size[0], 1e-9), 0.3, 2.0))
    fig = _new_figure((13.0, 9.5 * aspect + 4.0))
    top, side = fig.subplots(2, 1, height_ratios=(9.5 * aspect, 2.5))
    buildings = [s for s in world.solids if isinstance(s, Prism) and s.kind == "building"]
    zones = [s for s in world.solids if s not in buildings]
    if buildings:
        heights = np.array([b.z1 for b in buildings])
        patches = PatchCollection([PathPatch(_path(b.polygon)) for b in buildings], cmap="viridis",
                                  edgecolors=np.where(heights[:, None] > ceiling, [[0, 0, 0, 1]], [[0, 0, 0, 0.25]]),
                                  linewidths=np.where(heights > ceiling, 1.2, 0.3), zorder=2)
        patches.set_array(np.minimum(heights, ceiling))
        top.add_collection(patches)
        fig.colorbar(patches, ax=top, shrink=0.6, pad=0.08, label=f"building height [m] (ceiling {ceiling:g} m)")
    for z in zones:
        patch = PathPatch(_path(z.polygon)) if isinstance(z, Prism) else Circle((z.cx, z.cy), z.r)
        patch.set(facecolor=style.threat, alpha=0.18, edgecolor=style.threat, hatch="//", zorder=3)
        top.add_patch(patch)
    route, wp = out.result.path, out.waypoints
    top.plot(route[:, 0], route[:, 1], "--", color=style.grid_path, lw=1.0, zorder=4)
    top.plot(samples.pos[:, 0], samples.pos[:, 1], color=style.trajectory, lw=2.0, zorder=5)
    top.plot(wp[:, 0], wp[:, 1], "o", color=style.waypoint, ms=4, zorder=6)
    top.plot(*out.problem.start[:2], "^", ms=11, color=style.start, mec="black", zorder=7)
    top.plot(*out.problem.goal[:2], "*", ms=15, color=style.goal, mec="black", zorder=7)
    top.set_xlim(world.bounds_lo[0], world.bounds_hi[0])
    top.set_ylim(world.bounds_lo[1], world.bounds_hi[1])
    top.set_aspect("equal")
    top.set_xlabel("x east [m]")
    top.set_ylabel("y north [m]")
    _lonlat_axes(top, spec.home)
    top.legend(handles=[Patch(facecolor=style.threat, alpha=0.3, hatch="//", label="no-fly zone"),
                        Line2D([], [], ls="--", color=style.grid_path, label="planned route"),
                        Line2D([], [], marker="o", ls="", color=style.waypoint, label="flight path waypoints"),
                        Line2D([], [], color=style.trajectory, lw=2, label="trajectory")],
               loc="lower right", fontsize=9, framealpha=0.9)
    along = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(samples.pos, axis=0), axis=1))])
    side.plot(along, samples.pos[:, 2], color=style.trajectory, lw=1.5, label="height")
    for z, name in ((world.bounds_lo[2], "floor"), (ceiling, "ceiling")):
        side.axhline(z, color=style.limit, ls=":", lw=1.0)
        side.annotate(name, (along[-1], z), fontsize=8, ha="right", va="bottom", color=style.limit)
    side.set_xlabel("distance flown [m]")
    side.set_ylabel("height above home [m]")
    side.set_xlim(0.0, max(float(along[-1]), 1.0))
    fig.suptitle(plan_title(out), fontsize=11)
    return fig
