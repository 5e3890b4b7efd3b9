"""Figures of a planned mission and of planner convergence, rendered headless.

Two kinds of figure, both returned as a ``matplotlib.figure.Figure`` (no pyplot, so no global backend
state is touched and nothing ever opens a window):

- ``plan_figure``: the world, the grid path, the waypoints and the smoothed trajectory. A 3D view plus the
  three orthogonal projections (a 3D view alone hides obstacles behind each other), and the trajectory's
  speed, acceleration and clearance over time against the vehicle's limits and the safety margin. A world
  with a single flight level (the paper's 2D threat map, Fig. 3) gets one large top view instead.
- ``history_figure``: best cost per iteration for several planners (the paper's Fig. 9): median over seeds
  with the inter-quartile band; planners that do not iterate are horizontal reference lines.

matplotlib is imported inside the functions, so importing this module (and the CLI) stays cheap.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from .errors import UsageError
from .geometry import Box, Cylinder, Solid, World
from .pipeline import PipelineResult, solve
from .planners.base import PlanResult, planner_class, planner_specs
from .problem import PlanningProblem, build_problem
from .spec import MissionSpec

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

FloatArray = NDArray[np.float64]

FORMATS = (".png", ".svg", ".pdf")
AXIS_NAMES = ("x east [m]", "y north [m]", "z up [m]")
# (name, horizontal axis, vertical axis) of the orthogonal projections
PROJECTIONS = (("top (x-y)", 0, 1), ("side (y-z)", 1, 2), ("front (x-z)", 0, 2))


@dataclass(frozen=True)
class Style:
    """Colours and line widths shared by every panel, so a legend in one panel explains them all."""

    obstacle: str = "#7f8c9d"
    obstacle_edge: str = "#2f3b4a"
    obstacle_alpha: float = 0.35
    inflated_edge: str = "#8e44ad"
    threat: str = "#e74c3c"
    grid_path: str = "#555555"
    waypoint: str = "#ff8c00"
    trajectory: str = "#1f62d6"
    start: str = "#1a9641"
    goal: str = "#d7191c"
    limit: str = "#d7191c"
    grid_width: float = 1.0
    trajectory_width: float = 2.6
    dpi: int = 130


STYLE = Style()


def check_output(path: str | Path) -> Path:
    """The output path if its extension is a format we write (.png, .svg, .pdf); else a UsageError."""
    path = Path(path)
    if path.suffix.lower() not in FORMATS:
        raise UsageError(f"{path}: output must end in {', '.join(FORMATS)}")
    if not path.parent.is_dir():
        raise UsageError(f"{path}: directory {path.parent} does not exist")
    return path


def save_figure(fig: "Figure", path: str | Path, dpi: int = STYLE.dpi) -> Path:
    """Write ``fig`` to ``path``; the extension picks the format."""
    path = check_output(path)
    fig.savefig(path, dpi=dpi, metadata=_metadata(path))
    return path


def _metadata(path: Path) -> dict[str, Any]:
    """Reproducible files: no creation date in SVG/PDF output."""
    suffix = path.suffix.lower()
    if suffix == ".svg":
        return {"Date": None}
    if suffix == ".pdf":
        return {"CreationDate": None}
    return {}


def _new_figure(size: tuple[float, float]) -> "Figure":
    from matplotlib.figure import Figure

    return Figure(figsize=size, layout="constrained")


# --------------------------------------------------------------------------------------------- geometry


def box_faces(lo: FloatArray, hi: FloatArray) -> list[FloatArray]:
    """The six faces of an axis-aligned box, each a (4, 3) polygon."""
    x0, y0, z0 = lo
    x1, y1, z1 = hi
    c = np.array([[x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0],
                  [x0, y0, z1], [x1, y0, z1], [x1, y1, z1], [x0, y1, z1]])
    quads = ((0, 1, 2, 3), (4, 5, 6, 7), (0, 1, 5, 4), (2, 3, 7, 6), (1, 2, 6, 5), (0, 3, 7, 4))
    return [c[list(q)] for q in quads]


def cylinder_polygons(cyl: Cylinder, n: int = 40) -> tuple[list[FloatArray], list[FloatArray]]:
    """Side quads and the two cap polygons of a vertical cylinder."""
    a = np.linspace(0.0, 2.0 * np.pi, n + 1)
    x, y = cyl.cx + cyl.r * np.cos(a), cyl.cy + cyl.r * np.sin(a)
    side = [np.array([[x[i], y[i], cyl.z0], [x[i + 1], y[i + 1], cyl.z0],
                      [x[i + 1], y[i + 1], cyl.z1], [x[i], y[i], cyl.z1]]) for i in range(n)]
    caps = [np.column_stack([x[:-1], y[:-1], np.full(n, z)]) for z in (cyl.z0, cyl.z1)]
    return side, caps


def _bounds_edges(lo: FloatArray, hi: FloatArray) -> list[FloatArray]:
    """The 12 edges of the bounds box, each a (2, 3) segment."""
    faces = box_faces(lo, hi)
    edges = [np.array([f[i], f[(i + 1) % 4]]) for f in faces[:2] for i in range(4)]
    edges += [np.array([faces[0][i], faces[1][i]]) for i in range(4)]
    return edges


def _extent(world: World) -> FloatArray:
    """Bounds size per axis, never zero (a single flight level still needs a drawable box)."""
    size = world.bounds_hi - world.bounds_lo
    return np.where(size > 0, size, max(float(size.max()), 1.0) * 0.05)


def is_flat(problem: PlanningProblem) -> bool:
    """Whether the mission has a single flight level (the paper's 2D maps)."""
    return problem.grid.shape[2] == 1


# ------------------------------------------------------------------------------------------ 3D view


def _draw_solids_3d(ax: "Axes", solids: Sequence[Solid], style: Style) -> None:
    from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

    faces: list[FloatArray] = []
    smooth: list[FloatArray] = []
    rims: list[FloatArray] = []
    for s in solids:
        if isinstance(s, Box):
            faces += box_faces(s.lo, s.hi)
        else:
            side, caps = cylinder_polygons(s)
            smooth += side
            faces += caps
            rims += [np.vstack([c, c[:1]]) for c in caps]
    kw = {"facecolor": style.obstacle, "alpha": style.obstacle_alpha, "zorder": 1}
    if faces:
        ax.add_collection3d(Poly3DCollection(faces, edgecolor=style.obstacle_edge, linewidth=0.6, **kw))
    if smooth:
        ax.add_collection3d(Poly3DCollection(smooth, edgecolor="none", **kw))
        ax.add_collection3d(Line3DCollection(rims, colors=style.obstacle_edge, linewidths=0.6, zorder=1))


def _draw_threats_3d(ax: "Axes", world: World, style: Style) -> None:
    """Threat areas span all heights: draw their outline on the floor and the ceiling."""
    a = np.linspace(0.0, 2.0 * np.pi, 73)
    for t in world.threats:
        for z in (world.bounds_lo[2], world.bounds_hi[2]):
            ax.plot(t.cx + t.r * np.cos(a), t.cy + t.r * np.sin(a), np.full_like(a, z), color=style.threat,
                    linestyle="--", linewidth=1.0, zorder=2)


def _draw_route_3d(ax: "Axes", out: PipelineResult, traj_pos: FloatArray, style: Style) -> None:
    """Grid path, waypoints, trajectory and start/goal, drawn above the obstacles."""
    p, wp = out.result.path, out.waypoints
    ax.plot(*p.T, color=style.grid_path, linewidth=style.grid_width, linestyle=(0, (3, 2)), zorder=5)
    ax.plot(*traj_pos.T, color=style.trajectory, linewidth=style.trajectory_width, zorder=6)
    ax.scatter(*wp.T, s=36, marker="s", facecolor=style.waypoint, edgecolor="black", linewidth=0.6,
               zorder=7, depthshade=False)
    ax.scatter(*out.problem.start, s=110, marker="^", color=style.start, edgecolor="black", zorder=8,
               depthshade=False)
    ax.scatter(*out.problem.goal, s=170, marker="*", color=style.goal, edgecolor="black", zorder=8,
               depthshade=False)


def draw_3d(ax: "Axes", out: PipelineResult, traj_pos: FloatArray, style: Style = STYLE) -> None:
    """3D view: bounds wireframe, semi-transparent obstacles, the route; equal aspect from the bounds."""
    from mpl_toolkits.mplot3d.art3d import Line3DCollection

    world = out.problem.world
    ax.computed_zorder = False  # keep the route in front: mplot3d's depth sort hides lines in solids
    ax.add_collection3d(Line3DCollection(_bounds_edges(world.bounds_lo, world.bounds_hi), colors="#999999",
                                         linewidths=0.6, linestyles=":", zorder=0))
    _draw_solids_3d(ax, world.solids, style)
    _draw_threats_3d(ax, world, style)
    _draw_route_3d(ax, out, traj_pos, style)
    lo, hi = world.bounds_lo, world.bounds_lo + _extent(world)
    ax.set(xlim=(lo[0], hi[0]), ylim=(lo[1], hi[1]), zlim=(lo[2], hi[2]))
    ax.set_box_aspect(tuple(_extent(world)), zoom=1.05)
    ax.set_xlabel(AXIS_NAMES[0], labelpad=9)
    ax.set_ylabel(AXIS_NAMES[1], labelpad=9)
    ax.set_zlabel(AXIS_NAMES[2], labelpad=2)
    ax.view_init(elev=24, azim=-58)


def _legend_handles(world: World, style: Style) -> list[Any]:
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles: list[Any] = []
    if world.solids:
        handles.append(Patch(facecolor=style.obstacle, edgecolor=style.obstacle_edge,
                             alpha=style.obstacle_alpha + 0.2, label="obstacle"))
    if world.margin > 0 and world.solids:
        handles.append(Line2D([], [], color=style.inflated_edge, linestyle="--", linewidth=1.0,
                              label=f"inflated by {world.margin:g} m"))
    if world.threats:
        handles.append(Patch(facecolor=style.threat, edgecolor=style.threat, alpha=0.3, label="threat area"))
    handles += [
        Line2D([], [], color=style.grid_path, linewidth=style.grid_width, linestyle=(0, (3, 2)),
               label="grid path"),
        Line2D([], [], color=style.waypoint, marker="s", markeredgecolor="black", linestyle="none",
               label="waypoints"),
        Line2D([], [], color=style.trajectory, linewidth=style.trajectory_width, label="trajectory"),
        Line2D([], [], color=style.start, marker="^", markeredgecolor="black", markersize=9, linestyle="none",
               label="start"),
        Line2D([], [], color=style.goal, marker="*", markeredgecolor="black", markersize=12,
               linestyle="none", label="goal"),
    ]
    return handles


# ----------------------------------------------------------------------------------- 2D projections


def _solid_patch(solid: Solid, h: int, v: int, **kw: Any) -> Any:
    """The projection of a solid onto axes (h, v): a rectangle, or a circle for a cylinder seen from above."""
    from matplotlib.patches import Circle, Rectangle

    if isinstance(solid, Cylinder) and (h, v) == (0, 1):
        return Circle((solid.cx, solid.cy), solid.r, **kw)
    lo, hi = solid.lo, solid.hi
    return Rectangle((lo[h], lo[v]), hi[h] - lo[h], hi[v] - lo[v], **kw)


def _draw_obstacles_2d(ax: "Axes", world: World, h: int, v: int, style: Style) -> None:
    """Filled obstacle silhouettes with their outlines (overlaps stay visible), inflated outlines dashed."""
    for s in world.solids:
        ax.add_patch(_solid_patch(s, h, v, facecolor=style.obstacle, alpha=style.obstacle_alpha,
                                  edgecolor="none", zorder=1))
        ax.add_patch(_solid_patch(s, h, v, facecolor="none", edgecolor=style.obstacle_edge, linewidth=0.8,
                                  zorder=2))
    if world.margin > 0:
        for s in world.inflated:
            ax.add_patch(_solid_patch(s, h, v, facecolor="none", edgecolor=style.inflated_edge,
                                      linewidth=0.7, linestyle="--", zorder=2))


def _draw_threats_2d(ax: "Axes", world: World, style: Style, labels: bool) -> None:
    from matplotlib.patches import Circle

    for k, t in enumerate(world.threats, 1):
        ax.add_patch(Circle((t.cx, t.cy), t.r, facecolor=style.threat, alpha=0.18, edgecolor="none", zorder=1))
        ax.add_patch(Circle((t.cx, t.cy), t.r, facecolor="none", edgecolor=style.threat, linewidth=1.2,
                            zorder=2))
        if labels:
            ax.annotate(f"threat {k}\nr = {t.r:g} m", (t.cx, t.cy), ha="center", va="center", fontsize=8,
                        color="#8b1a1a", zorder=3,
                        bbox={"boxstyle": "round,pad=0.2", "facecolor": "white", "alpha": 0.6, "linewidth": 0})


def _draw_route_2d(ax: "Axes", out: PipelineResult, traj_pos: FloatArray, h: int, v: int,
                   style: Style) -> None:
    p, wp = out.result.path, out.waypoints
    ax.plot(p[:, h], p[:, v], color=style.grid_path, linewidth=style.grid_width, linestyle=(0, (3, 2)),
            zorder=4, label="grid path")
    ax.plot(traj_pos[:, h], traj_pos[:, v], color=style.trajectory, linewidth=style.trajectory_width,
            zorder=5, label="trajectory")
    ax.plot(wp[:, h], wp[:, v], linestyle="none", marker="s", markersize=5, color=style.waypoint,
            markeredgecolor="black", markeredgewidth=0.6, zorder=6, label="waypoints")
    s, g = out.problem.start, out.problem.goal
    ax.plot(s[h], s[v], marker="^", markersize=9, color=style.start, markeredgecolor="black", zorder=7,
            linestyle="none", label="start")
    ax.plot(g[h], g[v], marker="*", markersize=13, color=style.goal, markeredgecolor="black", zorder=7,
            linestyle="none", label="goal")


def draw_projection(ax: "Axes", out: PipelineResult, traj_pos: FloatArray, h: int, v: int, title: str,
                    style: Style = STYLE, threat_labels: bool = False) -> None:
    """One orthogonal projection: obstacles as filled rectangles/circles, threats on the top view, the route."""
    world = out.problem.world
    _draw_obstacles_2d(ax, world, h, v, style)
    if (h, v) == (0, 1):
        _draw_threats_2d(ax, world, style, threat_labels)
    _draw_route_2d(ax, out, traj_pos, h, v, style)
    lo, size = world.bounds_lo, _extent(world)
    pad = 0.03 * max(size[h], size[v])
    ax.add_patch(_bounds_rectangle(lo, size, h, v))
    ax.set_xlim(lo[h] - pad, lo[h] + size[h] + pad)
    ax.set_ylim(lo[v] - pad, lo[v] + size[v] + pad)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel(AXIS_NAMES[h])
    ax.set_ylabel(AXIS_NAMES[v])
    ax.set_title(title, fontsize=10)
    ax.grid(True, linewidth=0.4, alpha=0.5)


def _bounds_rectangle(lo: FloatArray, size: FloatArray, h: int, v: int) -> Any:
    from matplotlib.patches import Rectangle

    return Rectangle((lo[h], lo[v]), size[h], size[v], facecolor="none", edgecolor="#999999", linewidth=0.8,
                     linestyle=":", zorder=0)


# ------------------------------------------------------------------------------------- time series


@dataclass(frozen=True)
class Samples:
    """The trajectory sampled for plotting: times, positions, speed, acceleration and clearance."""

    t: FloatArray
    pos: FloatArray
    speed: FloatArray
    accel: FloatArray
    clearance: FloatArray  # distance to the nearest raw obstacle (inf without obstacles)


def sample_trajectory(out: PipelineResult, points: int = 1500) -> Samples:
    """About ``points`` samples (at least 50 Hz) of the trajectory, enough to show its peaks."""
    traj = out.trajectory
    rate = max(50.0, points / max(traj.duration_s, 1e-9))
    t, pos, vel, acc = traj.sample(rate)
    return Samples(t, pos, np.linalg.norm(vel, axis=1), np.linalg.norm(acc, axis=1),
                   out.problem.world.clearance(pos))


def metres_in_threats(world: World, pos: FloatArray) -> float:
    """Length of the sampled polyline inside threat areas (a piece counts when its midpoint is inside)."""
    if len(pos) < 2:
        return 0.0
    inside = world.threat_mask(0.5 * (pos[1:] + pos[:-1]))
    return float(np.sum(np.linalg.norm(np.diff(pos, axis=0), axis=1)[inside]))


def _series_axes(ax: "Axes", out: PipelineResult, ylabel: str, title: str) -> None:
    for t in out.trajectory.waypoint_times_s[1:-1]:
        ax.axvline(t, color="#bbbbbb", linewidth=0.6, zorder=0)
    ax.set_xlim(0.0, max(out.trajectory.duration_s, 1e-6))
    ax.set_xlabel("time [s]")
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(True, linewidth=0.4, alpha=0.5)
    ax.legend(loc="lower right", fontsize=8, framealpha=0.85)


def draw_speed(ax: "Axes", out: PipelineResult, s: Samples, style: Style = STYLE) -> None:
    """Speed over time against the vehicle's maximum (and the cruise speed for reference)."""
    v = out.spec.vehicle
    ax.plot(s.t, s.speed, color=style.trajectory, linewidth=1.6, label="|v|")
    ax.axhline(v.max_speed_m_s, color=style.limit, linestyle="--", linewidth=1.2,
               label=f"max speed {v.max_speed_m_s:g} m/s")
    ax.axhline(v.cruise_speed_m_s, color="#777777", linestyle=":", linewidth=1.0,
               label=f"cruise {v.cruise_speed_m_s:g} m/s")
    ax.set_ylim(0.0, 1.15 * max(v.max_speed_m_s, float(s.speed.max())))
    _series_axes(ax, out, "speed [m/s]", "speed (grey lines: waypoints)")


def draw_accel(ax: "Axes", out: PipelineResult, s: Samples, style: Style = STYLE) -> None:
    """Acceleration magnitude over time against the vehicle's maximum."""
    amax = out.spec.vehicle.max_accel_m_s2
    ax.plot(s.t, s.accel, color="#7b3294", linewidth=1.4, label="|a|")
    ax.axhline(amax, color=style.limit, linestyle="--", linewidth=1.2, label=f"max accel {amax:g} m/s²")
    ax.set_ylim(0.0, 1.15 * max(amax, float(s.accel.max())))
    _series_axes(ax, out, "acceleration [m/s²]", "acceleration")


def draw_clearance(ax: "Axes", out: PipelineResult, s: Samples, style: Style = STYLE) -> None:
    """Distance to the nearest raw obstacle over time against the safety margin."""
    margin = out.spec.safety_margin_m
    if not np.all(np.isfinite(s.clearance)):
        ax.text(0.5, 0.5, "no solid obstacles", ha="center", va="center", transform=ax.transAxes)
        ax.set_axis_off()
        return
    ax.plot(s.t, s.clearance, color="#008080", linewidth=1.4, label="clearance")
    ax.axhline(margin, color=style.limit, linestyle="--", linewidth=1.2, label=f"safety margin {margin:g} m")
    k = int(np.argmin(s.clearance))
    ax.plot(s.t[k], s.clearance[k], marker="o", color="#008080", markersize=5, linestyle="none",
            label=f"min {s.clearance[k]:.2f} m")
    ax.set_ylim(min(0.0, margin) - 0.05, 1.08 * max(float(s.clearance.max()), margin) + 0.05)
    _series_axes(ax, out, "clearance [m]", "distance to nearest obstacle")
    ax.legend(loc="upper right", fontsize=8, framealpha=0.85)


def draw_run_history(ax: "Axes", result: PlanResult) -> None:
    """This run's best cost per iteration (the paper's Fig. 3c); a single point for non-iterative planners."""
    h = np.asarray(result.history, float)
    if len(h) > 1:
        ax.plot(np.arange(1, len(h) + 1), h, color="#1f62d6", linewidth=1.6, drawstyle="steps-post")
        _log_if_wide(ax, h)
    else:
        ax.axhline(result.cost.total, color="#1f62d6", linewidth=1.6)
        ax.text(0.5, 0.6, f"{result.planner} does not iterate", ha="center", transform=ax.transAxes)
    ax.annotate(f"final {result.cost.total:.2f}", xy=(1.0, 1.0), xycoords="axes fraction", ha="right",
                va="top", fontsize=8, xytext=(-4, -4), textcoords="offset points")
    _integer_iterations(ax)
    ax.set_ylabel("best cost")
    ax.set_title("best cost per iteration (this run)", fontsize=10)
    ax.grid(True, which="both", linewidth=0.4, alpha=0.5)


def _integer_iterations(ax: "Axes") -> None:
    from matplotlib.ticker import MaxNLocator

    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("iteration")


def _log_if_wide(ax: "Axes", values: FloatArray) -> None:
    """Log scale when the costs span more than a factor 4 (early C_end penalties dwarf the final cost)."""
    from matplotlib.ticker import LogLocator, NullFormatter, ScalarFormatter

    subs = (1.0, 2.0, 3.0, 5.0)
    v = values[np.isfinite(values) & (values > 0)]
    if len(v) and v.max() / v.min() > 4.0:
        ax.set_yscale("log")
        base = 10.0 ** np.floor(np.log10(0.97 * v.min()))
        ax.set_ylim(bottom=max(base * m for m in subs if base * m <= 0.97 * v.min()))  # a labelled tick below
        ax.yaxis.set_major_locator(LogLocator(subs=subs))
        ax.yaxis.set_major_formatter(ScalarFormatter())
        ax.yaxis.set_minor_formatter(NullFormatter())


# ------------------------------------------------------------------------------------- the figures


def plan_title(out: PipelineResult) -> str:
    """Mission, planner, variant, seed, cost and trajectory duration, plus the trajectory's key numbers."""
    r, rep = out.result, out.trajectory.report
    head = (f"{out.spec.name}: {r.planner} ({r.variant}), seed {r.seed}, cost {r.cost.total:.2f}, "
            f"trajectory {out.trajectory.duration_s:.1f} s")
    threat = f", {r.cost.threat:.2f} m inside threats" if out.problem.world.threats else ""
    tail = (f"grid path {r.cost.length_m:.2f} m, {r.cost.turns} turns{threat}; {len(out.waypoints)} waypoints; "
            f"max speed {rep.max_speed_m_s:.2f} m/s, max accel {rep.max_accel_m_s2:.2f} m/s²")
    if out.problem.world.solids:
        tail += f", min clearance {rep.min_clearance_m:.2f} m"
    return f"{head}\n{tail}"


def plan_figure(out: PipelineResult, style: Style = STYLE) -> "Figure":
    """The figure of one planned mission on a voxel grid (3D layout, or a top-view layout for a single flight
    level); a site's figure is ``uavgso.sites.plot.site_figure``."""
    samples = sample_trajectory(out)
    fig = _flat_figure(out, samples, style) if is_flat(out.problem) else _figure_3d(out, samples, style)
    fig.suptitle(plan_title(out), fontsize=11)
    return fig


@dataclass(frozen=True)
class ProjectionRow:
    """One row of the projection panel: the views in it (indices into PROJECTIONS), each at ``width``
    (a fraction of the panel's width)."""

    views: tuple[int, ...]
    width: float


def pack_projections(extent: FloatArray, wide: float = 2.0) -> list[ProjectionRow]:
    """Rows of the projection panel: a view at least ``wide`` times wider than tall gets a full-width row,
    the others go two to a row at half width (so a 20 x 5 m top view is not shrunk into a square slot)."""
    aspect = [extent[h] / extent[v] for _, h, v in PROJECTIONS]
    rows = [ProjectionRow((k,), 1.0) for k, a in enumerate(aspect) if a >= wide]
    narrow = [k for k, a in enumerate(aspect) if a < wide]
    pairs = [ProjectionRow(tuple(narrow[i:i + 2]), 0.5) for i in range(0, len(narrow), 2)]
    return pairs[:1] + rows + pairs[1:] if 0 in narrow else rows + pairs


def _row_height(extent: FloatArray, row: ProjectionRow) -> float:
    """Relative height of a row in a panel of unit width, plus room for the title and axis labels;
    clamped so that no row gets absurdly tall or flat."""
    natural = max(row.width * extent[PROJECTIONS[k][2]] / extent[PROJECTIONS[k][1]] for k in row.views)
    return float(np.clip(natural, 0.15, 1.1)) + 0.2


def _draw_projections(fig: "Figure", slot: Any, out: PipelineResult, pos: FloatArray, style: Style) -> None:
    """The three projections in ``slot``, packed by their aspect ratios."""
    extent = _extent(out.problem.world)
    rows = pack_projections(extent)
    grid = slot.subgridspec(len(rows), 1, height_ratios=[_row_height(extent, r) for r in rows])
    for i, row in enumerate(rows):
        if len(row.views) == 1 and row.width < 1.0:  # a lone narrow view: centred at its width
            side = (1.0 - row.width) / 2
            cells = [grid[i].subgridspec(1, 3, width_ratios=(side, row.width, side))[1]]
        else:
            cells = list(grid[i].subgridspec(1, len(row.views)))
        for cell, k in zip(cells, row.views):
            title, h, v = PROJECTIONS[k]
            draw_projection(fig.add_subplot(cell), out, pos, h, v, title, style)


def _figure_3d(out: PipelineResult, s: Samples, style: Style) -> "Figure":
    """3D view and the projections side by side; speed, acceleration, clearance and history below."""
    fig = _new_figure((20.0, 13.5))
    gs = fig.add_gridspec(2, 1, height_ratios=(2.5, 1.0))
    top = gs[0].subgridspec(1, 2, width_ratios=(1.2, 1.0))
    draw_3d(fig.add_subplot(top[0], projection="3d"), out, s.pos, style)
    _draw_projections(fig, top[1], out, s.pos, style)
    bottom = gs[1].subgridspec(1, 4)
    for cell, draw in zip(bottom, (draw_speed, draw_accel, draw_clearance)):
        draw(fig.add_subplot(cell), out, s, style)
    draw_run_history(fig.add_subplot(bottom[3]), out.result)
    handles = _legend_handles(out.problem.world, style)
    fig.legend(handles=handles, loc="outside lower center", ncol=len(handles), fontsize=10, frameon=False)
    return fig


def _flat_figure(out: PipelineResult, s: Samples, style: Style) -> "Figure":
    """Single flight level (the paper's Fig. 3): a large top view, time series and history beside it."""
    fig = _new_figure((15.0, 10.0))
    right = [draw_speed, draw_accel] + ([draw_clearance] if out.problem.world.solids else [])
    gs = fig.add_gridspec(len(right) + 1, 2, width_ratios=(1.25, 1.0))
    top = fig.add_subplot(gs[:, 0])
    world = out.problem.world
    title = f"top view, flight level z = {world.bounds_lo[2]:g} m"
    if world.threats:
        title += f"; trajectory: {metres_in_threats(world, s.pos):.2f} m inside threat areas"
    draw_projection(top, out, s.pos, 0, 1, title, style, threat_labels=True)
    top.legend(handles=_legend_handles(out.problem.world, style), loc="upper right", fontsize=9,
               framealpha=0.9)
    for k, draw in enumerate(right):
        draw(fig.add_subplot(gs[k, 1]), out, s, style)
    draw_run_history(fig.add_subplot(gs[len(right), 1]), out.result)
    return fig


# ------------------------------------------------------------------------------------- convergence


@dataclass(frozen=True)
class HistoryRuns:
    """The runs of one planner entry in a convergence chart."""

    label: str
    results: tuple[PlanResult, ...]
    iterates: bool  # False: one deterministic run, drawn as a reference line


def parse_planner_entry(entry: str, variant: str | None = None) -> tuple[str, str | None]:
    """``NAME`` or ``NAME:VARIANT`` (e.g. ``mgso:paper``); ``variant`` is the default for a bare name."""
    name, _, var = entry.strip().partition(":")
    if not name:
        raise UsageError(f"bad planner entry {entry!r}: expected NAME or NAME:VARIANT")
    planner_class(name)  # one-line UsageError for an unknown planner
    return name, (var or variant)


def collect_histories(spec: MissionSpec, entries: Sequence[str], seeds: Sequence[int], *,
                      population: int | None = None, iterations: int | None = None,
                      variant: str | None = None, problem: PlanningProblem | None = None) -> list[HistoryRuns]:
    """Solve the grid path for each planner entry and seed (one run for planners that do not iterate)."""
    if not seeds:
        raise UsageError("need at least one seed")
    problem = problem or build_problem(spec)
    runs = []
    for entry in entries:
        name, var = parse_planner_entry(entry, variant)
        iterates = planner_specs(name).iterative
        results = tuple(solve(spec, name, seed, problem, population=population, iterations=iterations,
                              variant=var) for seed in (seeds if iterates else seeds[:1]))
        runs.append(HistoryRuns(f"{name} ({results[0].variant})", results, iterates))
    return runs


def _history_matrix(results: Sequence[PlanResult]) -> FloatArray:
    """(seeds, iterations) best costs; shorter histories are padded with their last value."""
    n = max(len(r.history) for r in results)
    rows = [list(r.history) + [r.history[-1]] * (n - len(r.history)) for r in results]
    return np.asarray(rows, float)


HISTORY_COLOURS = ("#1f62d6", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#17becf", "#bcbd22")
REFERENCE_STYLES = (("#222222", "--"), ("#7f7f7f", "-."), ("#222222", ":"), ("#7f7f7f", (0, (5, 1, 1, 1))))


def _draw_median_band(ax: "Axes", run: HistoryRuns, colour: str, band_alpha: float) -> FloatArray:
    """Median best cost over the seeds as a step line, the inter-quartile range as a band."""
    h = _history_matrix(run.results)
    x = np.arange(1, h.shape[1] + 1)
    med = np.median(h, axis=0)
    reached = sum(r.reached for r in run.results)
    ax.plot(x, med, color=colour, linewidth=2.0, drawstyle="steps-post", zorder=3,
            label=f"{run.label}: {med[-1]:.2f}, {reached}/{len(h)} reach the goal")
    if len(h) > 1:
        q1, q3 = np.percentile(h, [25, 75], axis=0)
        ax.fill_between(x, q1, q3, color=colour, alpha=band_alpha, step="post", linewidth=0, zorder=1)
    return h.ravel()


def history_figure(spec: MissionSpec, runs: Sequence[HistoryRuns]) -> "Figure":
    """Best cost per iteration (the paper's Fig. 9): median over seeds with the inter-quartile band;
    planners that do not iterate as horizontal reference lines."""
    fig = _new_figure((12.5, 6.0))
    ax = fig.add_subplot()
    iterative = [r for r in runs if r.iterates]
    band_alpha = 0.2 if len(iterative) <= 2 else 0.1  # many overlapping bands turn to mud
    costs = [_draw_median_band(ax, run, HISTORY_COLOURS[k % len(HISTORY_COLOURS)], band_alpha)
             for k, run in enumerate(iterative)]
    for k, run in enumerate(r for r in runs if not r.iterates):
        cost = run.results[0].cost.total
        colour, dash = REFERENCE_STYLES[k % len(REFERENCE_STYLES)]
        ax.axhline(cost, color=colour, linestyle=dash, linewidth=1.4, zorder=4, label=f"{run.label}: {cost:.2f}")
        costs.append(np.array([cost]))
    if costs:
        _log_if_wide(ax, np.concatenate(costs))
    _integer_iterations(ax)
    ax.set_ylabel("best cost (eq. 4)")
    ax.grid(True, which="both", linewidth=0.4, alpha=0.5)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=9, framealpha=0.9,
              title="final median cost" if iterative else "cost", title_fontsize=9)
    n_seeds = max((len(r.results) for r in iterative), default=1)
    ax.set_title(_history_title(spec, runs, n_seeds), fontsize=11)
    ax.annotate(f"A path that stops short of the goal pays k3 = {spec.cost.k3:g} per metre it ends away from it "
                "(C_end),\nwhich dominates the early iterations; log scale when the costs span more than a factor 4.",
                xy=(0.0, 0.0), xycoords="axes fraction", xytext=(0, -30), textcoords="offset points",
                fontsize=8, color="#555555", ha="left", va="top")
    return fig


def _history_title(spec: MissionSpec, runs: Sequence[HistoryRuns], n_seeds: int) -> str:
    params = next((r.results[0].params for r in runs if r.iterates), {})
    budget = (f"population {params['population']}, {params['iterations']} iterations"
              if "population" in params and "iterations" in params else "")
    over = (f"median of {n_seeds} seeds, band: inter-quartile range" if n_seeds > 1
            else f"seed {next((r.results[0].seed for r in runs), '')}")
    return f"{spec.name}: best cost per iteration\n{', '.join(x for x in (budget, over) if x)}"
