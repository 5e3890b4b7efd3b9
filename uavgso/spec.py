"""Mission files: the YAML schema (a public contract) and its loader with one-line errors.

A mission file describes the world in a local ENU frame (metres, z = height above ``home``), the query
(start, goal), the cost weights, the planner and its parameters, the vehicle limits and how the plan
compiles to a MAVLink mission. Unknown keys are errors, so typos never pass silently, and so are
infinite or NaN numbers (``.inf``, ``.nan``): no key means anything by them.

A *site* mission may also take its obstacles from files (``obstacles_from``: GeoJSON buildings and no-fly
zones, a QGroundControl ``.plan`` geofence), its start and goal as geodetic points, ``bounds: auto`` and an
``altitude`` band. ``parse_mission`` resolves those into the plain ENU form (``uavgso.sites.resolve``), so
every other stage sees only ENU obstacles, points and bounds.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal, Union

import yaml
from pydantic import (BaseModel, ConfigDict, Discriminator, Field, Tag, ValidationError, field_validator,
                      model_validator)

from .errors import MissionFileError

#: No multicopter accelerates harder (100 g); the trajectory's timing overflows far beyond it (1e30).
MAX_ACCEL_M_S2 = 1000.0
#: Likewise for jerk (the time law's cube roots lose all precision far beyond it).
MAX_JERK_M_S3 = 100000.0

Vec3 = tuple[float, float, float]
Vec2 = tuple[float, float]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class Home(_Model):
    """Geodetic origin of the local ENU frame."""

    lat_deg: float = Field(ge=-90, le=90)
    lon_deg: float = Field(ge=-180, le=180)
    alt_amsl_m: float = 0.0


class Bounds(_Model):
    min: Vec3
    max: Vec3

    @model_validator(mode="after")
    def _ordered(self) -> "Bounds":
        for axis, (lo, hi) in zip("xyz", zip(self.min, self.max)):
            if not (math.isfinite(lo) and math.isfinite(hi)) or hi < lo:
                raise ValueError(f"max.{axis} ({hi}) must be >= min.{axis} ({lo})")
        return self


class GridSpec(_Model):
    """Grid spacing: either ``step_m`` for all axes, or ``step_xy_m`` and ``step_z_m``."""

    step_m: float | None = Field(default=None, gt=0)
    step_xy_m: float | None = Field(default=None, gt=0)
    step_z_m: float | None = Field(default=None, gt=0)
    max_memory_mb: float = Field(default=2048.0, gt=0)

    @model_validator(mode="after")
    def _one_form(self) -> "GridSpec":
        if self.step_m is None and (self.step_xy_m is None or self.step_z_m is None):
            raise ValueError("give step_m, or both step_xy_m and step_z_m")
        if self.step_m is not None and (self.step_xy_m is not None or self.step_z_m is not None):
            raise ValueError("give step_m or step_xy_m/step_z_m, not both")
        return self

    @property
    def steps(self) -> Vec3:
        if self.step_m is not None:
            return (self.step_m, self.step_m, self.step_m)
        return (self.step_xy_m, self.step_xy_m, self.step_z_m)  # type: ignore[return-value]


class BoxSpec(_Model):
    """Axis-aligned box, min corner to max corner (closed set)."""

    type: Literal["box"]
    min: Vec3
    max: Vec3

    @model_validator(mode="after")
    def _ordered(self) -> "BoxSpec":
        for axis, (lo, hi) in zip("xyz", zip(self.min, self.max)):
            if hi < lo:
                raise ValueError(f"max.{axis} ({hi}) must be >= min.{axis} ({lo})")
        return self


class CylinderSpec(_Model):
    """Vertical cylinder: centre (x, y), radius, and z range [bottom, top] (closed set)."""

    type: Literal["cylinder"]
    center: Vec2
    radius_m: float = Field(gt=0)
    z: Vec2

    @field_validator("z")
    @classmethod
    def _z_ordered(cls, v: Vec2) -> Vec2:
        if v[1] < v[0]:
            raise ValueError("z must be [bottom, top] with top >= bottom")
        return v


class ThreatSpec(_Model):
    """Soft circular threat area (the paper's 2D radar map): flyable, but each metre inside costs k_threat."""

    type: Literal["threat"]
    center: Vec2
    radius_m: float = Field(gt=0)


Ring = list[Vec2]


class PrismSpec(_Model):
    """A vertical prism (a building): a polygon footprint in x, y (outer ring, optional holes; a ring may
    repeat its first point at the end) from z[0] to z[1] (closed set). ``source`` says where it came from
    (a file and feature), for error messages."""

    type: Literal["prism"]
    footprint: Ring = Field(min_length=3)
    holes: list[Annotated[Ring, Field(min_length=3)]] = Field(default_factory=list)
    z: Vec2
    source: str | None = None

    @field_validator("z")
    @classmethod
    def _z_ordered(cls, v: Vec2) -> Vec2:
        if v[1] <= v[0]:
            raise ValueError("z must be [bottom, top] with top > bottom")
        return v


class NoFlySpec(_Model):
    """A no-fly zone at every height: a polygon (with optional holes) or a circle (``center``, ``radius_m``)."""

    type: Literal["no_fly"]
    polygon: Ring | None = Field(default=None, min_length=3)
    holes: list[Annotated[Ring, Field(min_length=3)]] = Field(default_factory=list)
    center: Vec2 | None = None
    radius_m: float | None = Field(default=None, gt=0)
    source: str | None = None

    @model_validator(mode="after")
    def _one_shape(self) -> "NoFlySpec":
        circle = self.center is not None or self.radius_m is not None
        if (self.polygon is None) == (not circle) or (circle and (self.center is None or self.radius_m is None)):
            raise ValueError("give polygon (and holes), or center and radius_m")
        if circle and self.holes:
            raise ValueError("a circle has no holes")
        return self


ObstacleSpec = Annotated[Union[BoxSpec, CylinderSpec, ThreatSpec, PrismSpec, NoFlySpec],
                         Field(discriminator="type")]


class GeoJsonSource(_Model):
    """Obstacles from a GeoJSON file (RFC 7946: lon/lat, Polygon and MultiPolygon features). Buildings are
    prisms from ``min_height_property`` (default the ground) to their height: ``height_property``, else
    ``levels_property`` times ``level_height_m``, else ``default_height_m``; ``kind: no_fly`` makes every
    footprint a no-fly zone at every height (heights are not read)."""

    geojson: str
    kind: Literal["building", "no_fly"] = "building"
    height_property: str = "height"
    levels_property: str = "building:levels"
    min_height_property: str = "min_height"
    level_height_m: float = Field(default=3.0, gt=0)
    default_height_m: float | None = Field(default=None, gt=0)


class PlanFenceSource(_Model):
    """Obstacles from a QGroundControl ``.plan`` file's geofence: exclusion polygons and circles are no-fly
    zones; inclusion polygons and circles bound the map (outside them is a no-fly zone)."""

    plan_fence: str


def _source_kind(value: Any) -> str | None:
    if isinstance(value, (GeoJsonSource, PlanFenceSource)):
        return "geojson" if isinstance(value, GeoJsonSource) else "plan_fence"
    if isinstance(value, dict):
        return "geojson" if "geojson" in value else "plan_fence" if "plan_fence" in value else None
    return None


ObstacleSource = Annotated[Union[Annotated[GeoJsonSource, Tag("geojson")], Annotated[PlanFenceSource, Tag("plan_fence")]],
                           Discriminator(_source_kind, custom_error_type="source",
                                         custom_error_message="give {geojson: FILE, ...} or {plan_fence: FILE}")]


class GeodeticPoint(_Model):
    """A point given by latitude, longitude and height above home (metres): it becomes the ENU point of its
    position around home at z = ``height_m``."""

    lat_deg: float = Field(ge=-90, le=90)
    lon_deg: float = Field(ge=-180, le=180)
    height_m: float


def _point_kind(value: Any) -> str | None:
    return "geodetic" if isinstance(value, (dict, GeodeticPoint)) else "enu"


Point = Annotated[Union[Annotated[Vec3, Tag("enu")], Annotated[GeodeticPoint, Tag("geodetic")]],
                  Discriminator(_point_kind)]


def _bounds_kind(value: Any) -> str | None:
    return "auto" if isinstance(value, str) else "box"


MapBounds = Annotated[Union[Annotated[Bounds, Tag("box")], Annotated[Literal["auto"], Tag("auto")]],
                      Discriminator(_bounds_kind)]


class AltitudeSpec(_Model):
    """The flight band: heights above home the plan keeps within (the map's z range)."""

    min_height_m: float = 0.0
    max_height_m: float

    @model_validator(mode="after")
    def _ordered(self) -> "AltitudeSpec":
        if self.max_height_m <= self.min_height_m:
            raise ValueError(f"max_height_m ({self.max_height_m}) must be > min_height_m ({self.min_height_m})")
        return self


class CostSpec(_Model):
    """Eq. 4: C = k1*C_fuel + k2*C_turns + k3*C_end (+ k_threat * metres inside threat areas)."""

    k1: float = Field(default=1.0, ge=0)
    k2: float = Field(default=1.0, ge=0)
    k3: float = Field(default=80.0, ge=0)
    k_threat: float = Field(default=10.0, ge=0)
    fuel: Literal["length", "nodes"] = "length"


class PlannerSpec(BaseModel):
    """Planner choice and budget; any further key is a parameter of that planner, checked by it."""

    model_config = ConfigDict(extra="allow", frozen=True, allow_inf_nan=False)

    algorithm: str = "mgso"
    population: int = Field(default=25, ge=1)
    iterations: int = Field(default=40, ge=0)
    seed: int = Field(default=1, ge=0)

    @property
    def params(self) -> dict[str, Any]:
        """The planner-specific keys (everything but algorithm/population/iterations/seed)."""
        return dict(self.model_extra or {})


class VehicleSpec(_Model):
    """The vehicle's limits. Defaults of the jerk and the vertical speeds are PX4's (MPC_JERK_AUTO,
    MPC_Z_VEL_MAX_UP, MPC_Z_VEL_MAX_DN); only the ``smooth`` trajectory is held to them."""

    cruise_speed_m_s: float = Field(default=2.0, gt=0)
    max_speed_m_s: float = Field(default=3.0, gt=0)
    max_accel_m_s2: float = Field(default=2.0, gt=0, le=MAX_ACCEL_M_S2)
    max_jerk_m_s3: float = Field(default=4.0, gt=0, le=MAX_JERK_M_S3)
    max_climb_m_s: float = Field(default=3.0, gt=0)
    max_descent_m_s: float = Field(default=1.5, gt=0)
    acceptance_radius_m: float = Field(default=0.5, gt=0)

    @model_validator(mode="after")
    def _speeds(self) -> "VehicleSpec":
        if self.cruise_speed_m_s > self.max_speed_m_s:
            raise ValueError("cruise_speed_m_s must not exceed max_speed_m_s")
        return self


class MissionCompileSpec(_Model):
    """How the plan compiles to a MAVLink mission."""

    end: Literal["rtl", "land", "loiter"] = "rtl"
    loiter_time_s: float = Field(default=0.0, ge=0)
    autopilot: Literal["px4", "ardupilot"] = "px4"
    fence: bool = True


TRAJECTORY_MODES = ("smooth", "blend", "rest", "paper")  # "paper" is "rest", the paper's quintic


class FlightSpec(_Model):
    """How the plan is flown. ``corridor_m``: how far the vehicle may stray from the planned path. When
    set, plans keep that much clearance beyond ``safety_margin_m`` (the planner's obstacles are inflated by
    both), so a vehicle inside the corridor never enters an obstacle inflated by the safety margin; ``fly``
    holds the vehicle and fails when it leaves the corridor. Unset: plans are unchanged and ``fly``'s
    corridor is ``safety_margin_m``.

    ``path``: the polyline flown (``uavgso.flightpath``): ``shortest`` (default), ``planned`` (the
    planner's way round the obstacles, shortened) or ``paper`` (Algorithm 4's waypoints as they are).
    ``standoff_m``: room the flight path keeps from the inflated obstacles where it can, for rounding its
    corners. ``trajectory``: ``smooth`` (default; time-optimal, jerk-limited, non-stop), ``blend`` or
    ``rest``/``paper`` (the paper's quintic, at rest at every waypoint)."""

    corridor_m: float | None = Field(default=None, ge=0, allow_inf_nan=False)
    path: Literal["shortest", "planned", "paper"] = "shortest"
    standoff_m: float = Field(default=0.1, ge=0, allow_inf_nan=False)
    trajectory: Literal["smooth", "blend", "rest", "paper"] = "smooth"


class MissionSpec(_Model):
    """One mission file."""

    name: str
    home: Home
    bounds: MapBounds
    grid: GridSpec
    safety_margin_m: float = Field(default=0.0, ge=0)
    obstacles: list[ObstacleSpec] = Field(default_factory=list)
    obstacles_from: list[ObstacleSource] = Field(default_factory=list)
    altitude: AltitudeSpec | None = None
    start: Point
    goal: Point
    cost: CostSpec = CostSpec()
    planner: PlannerSpec = PlannerSpec()
    vehicle: VehicleSpec = VehicleSpec()
    mission: MissionCompileSpec = MissionCompileSpec()
    flight: FlightSpec = FlightSpec()

    @property
    def has_site_inputs(self) -> bool:
        """Whether ``parse_mission`` has site inputs to resolve (files, geodetic points, auto bounds, a band)."""
        return bool(self.obstacles_from or self.altitude is not None or self.bounds == "auto"
                    or isinstance(self.start, GeodeticPoint) or isinstance(self.goal, GeodeticPoint))

    @property
    def is_site(self) -> bool:
        """A mission with prism (building) or no-fly obstacles: only the site planner (``anyangle``) runs on
        it, the paper's planners need a voxel grid of boxes and cylinders."""
        return any(isinstance(ob, (PrismSpec, NoFlySpec)) for ob in self.obstacles)

    @property
    def planning_margin_m(self) -> float:
        """How far plans keep from the raw obstacles: the safety margin plus the flight corridor, if set."""
        return self.safety_margin_m + (self.flight.corridor_m or 0.0)

    @property
    def corridor_m(self) -> float:
        """The flight corridor's half-width: ``flight.corridor_m``, else ``safety_margin_m``."""
        return self.flight.corridor_m if self.flight.corridor_m is not None else self.safety_margin_m

    def with_planner(self, **changes: Any) -> "MissionSpec":
        """A copy with planner keys replaced (None values are ignored), e.g. from CLI flags."""
        data = self.planner.model_dump()
        data.update({k: v for k, v in changes.items() if v is not None})
        return self.model_copy(update={"planner": PlannerSpec(**data)})


def _format_error(exc: ValidationError) -> str:
    err = exc.errors()[0]
    loc = ".".join(str(p) for p in err["loc"]) or "(top level)"
    msg = err["msg"].removeprefix("Value error, ")
    more = f" (+{exc.error_count() - 1} more)" if exc.error_count() > 1 else ""
    return f"{loc}: {msg}{more}"


def validate_mission(data: Any, source: str = "<mission>") -> MissionSpec:
    """Validate a decoded mission mapping as it stands (site inputs unresolved); MissionFileError naming the
    bad key."""
    if not isinstance(data, dict):
        raise MissionFileError(f"{source}: a mission file must be a YAML mapping")
    try:
        return MissionSpec.model_validate(data)
    except ValidationError as exc:
        raise MissionFileError(f"{source}: {_format_error(exc)}") from None


def dump_mission(spec: MissionSpec) -> str:
    """The mission as YAML text that ``load_mission`` reads back to an equal spec."""
    data = spec.model_dump(mode="json", exclude_none=True)
    if not data.get("obstacles_from"):
        data.pop("obstacles_from", None)  # resolved (or never there): the obstacles are in the list
    return yaml.safe_dump(data, sort_keys=False)
