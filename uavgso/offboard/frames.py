"""The plan's ENU frame (origin = the mission's home) mapped to the vehicle's local NED frame.

The vehicle's LOCAL_POSITION_NED (and the SET_POSITION_TARGET_LOCAL_NED it obeys) is relative to its
*local origin*: where its estimator started (PX4: the EKF origin, GPS_GLOBAL_ORIGIN; ArduPilot: the EKF
origin, also GPS_GLOBAL_ORIGIN). That is generally not the plan's home, and not the vehicle's home
either (home is reset at arming, the origin is not). So a plan point p (ENU metres around the plan's
home, z = height above home) becomes a local NED setpoint in three steps:

1. horizontally through geodetic coordinates: p -> (lat, lon) around the plan's home, then (lat, lon) ->
   north/east around the vehicle's origin (pymap3d, exact on the ellipsoid; the two tangent planes are
   not parallel, which matters at kilometres, not here);
2. vertically relative to the ground the vehicle took off from: plan z = 0 is the vehicle's own local D
   while it stood there before arming (``home_down_m``, down positive), which is what its position
   estimate says about that ground; a vehicle found already flying gets its *home* instead, which lies
   ``origin_alt - home_alt`` metres below the origin. Home is the reference MAVLink missions use too
   (GLOBAL_RELATIVE_ALT), and both autopilots set it at arming where the vehicle stands;
3. NED axes: N = y, E = x, D = -z.

Both directions are exact to micrometres over a mission area (the inverse neglects the height of the
tangent plane above the ellipsoid, d^2 / 2R, in the horizontal conversion: 3 um at 500 m).

:func:`frame_from_vehicle` builds it from GPS_GLOBAL_ORIGIN and the ground (or HOME_POSITION); without a
global origin, :func:`frame_from_home` from HOME_POSITION's geodetic and local positions (a vehicle already
flying), :func:`frame_from_here` from the vehicle's current local position when it stands at the plan's
start; and :meth:`LocalFrame.identity` when the vehicle's local origin *is* the plan's home on the ground.
See docs/frames-and-altitudes.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..geo import enu_to_geodetic, enu_to_ned, geodetic_to_enu, ned_to_enu
from ..mission.items import GeoPoint
from ..spec import Home

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class LocalFrame:
    """How plan ENU points map to the vehicle's local NED frame.

    ``origin`` is the vehicle's local origin (None: a purely local frame whose horizontal offset is
    ``offset_ned_m``); ``home_down_m`` is the local D of the vehicle's home altitude (plan z = 0);
    ``method`` says how it was found, for reports.
    """

    plan_home: Home
    origin: GeoPoint | None
    home_down_m: float
    offset_ned_m: tuple[float, float] = (0.0, 0.0)
    method: str = "identity"

    @classmethod
    def identity(cls, plan_home: Home) -> "LocalFrame":
        """The vehicle's local origin is the plan's home, on the ground (e.g. a SITL started there)."""
        return cls(plan_home, None, 0.0, (0.0, 0.0), "identity")

    def _origin_home(self) -> Home:
        assert self.origin is not None
        # The reference height is the plan's: only horizontal positions go through geodesy (see step 2).
        return Home(lat_deg=self.origin.lat_deg, lon_deg=self.origin.lon_deg, alt_amsl_m=self.plan_home.alt_amsl_m)

    def enu_to_ned(self, points: ArrayLike) -> FloatArray:
        """(N, 3) plan ENU positions -> (N, 3) vehicle local NED positions."""
        pts = np.atleast_2d(np.asarray(points, dtype=np.float64))
        if self.origin is None:
            ned = enu_to_ned(pts)
            ned[:, 0] += self.offset_ned_m[0]
            ned[:, 1] += self.offset_ned_m[1]
        else:
            lat, lon, _ = enu_to_geodetic(np.column_stack([pts[:, :2], np.zeros(len(pts))]), self.plan_home)
            horiz = geodetic_to_enu(lat, lon, np.zeros(len(pts)), self._origin_home())
            ned = np.column_stack([horiz[:, 1], horiz[:, 0], -pts[:, 2]])
        ned[:, 2] += self.home_down_m
        return ned

    def ned_to_enu(self, points: ArrayLike) -> FloatArray:
        """(N, 3) vehicle local NED positions -> (N, 3) plan ENU positions (the inverse of :meth:`enu_to_ned`)."""
        ned = np.atleast_2d(np.asarray(points, dtype=np.float64)).copy()
        ned[:, 2] -= self.home_down_m
        if self.origin is None:
            ned[:, 0] -= self.offset_ned_m[0]
            ned[:, 1] -= self.offset_ned_m[1]
            return ned_to_enu(ned)
        lat, lon, _ = enu_to_geodetic(np.column_stack([ned[:, 1], ned[:, 0], np.zeros(len(ned))]),
                                      self._origin_home())
        horiz = geodetic_to_enu(lat, lon, np.zeros(len(ned)), self.plan_home)
        return np.column_stack([horiz[:, 0], horiz[:, 1], -ned[:, 2]])

    def vectors_to_ned(self, vectors: ArrayLike) -> FloatArray:
        """Velocities or accelerations: only the axes change (the tangent planes' rotation is far below
        float32 resolution over a mission area)."""
        return enu_to_ned(np.atleast_2d(np.asarray(vectors, dtype=np.float64)))

    def vectors_to_enu(self, vectors: ArrayLike) -> FloatArray:
        return ned_to_enu(np.atleast_2d(np.asarray(vectors, dtype=np.float64)))

    def describe(self) -> str:
        """One line for logs and reports."""
        plan_home_ned = self.enu_to_ned([0.0, 0.0, 0.0])[0]
        return (f"{self.method}: plan home at local NED ({plan_home_ned[0]:.2f}, {plan_home_ned[1]:.2f}, "
                f"{plan_home_ned[2]:.2f}) m")


def frame_from_vehicle(plan_home: Home, origin: GeoPoint, home: GeoPoint | None,
                       ground_down_m: float | None = None) -> LocalFrame:
    """The mapping from the vehicle's GPS_GLOBAL_ORIGIN and, for heights, the ground it stands on.

    ``ground_down_m`` is the vehicle's own local D while it stood on the ground (disarmed, before takeoff):
    plan z = 0 is there. It is the better datum: PX4 SIH's HOME_POSITION altitude jumped by up to 1.6 m
    within seconds on the ground and sat 0.6-1 m off the altitude its own position estimate gave there.
    Without it, plan z = 0 is the HOME_POSITION altitude (AMSL), else the plan home's.
    """
    for name, value in (("origin latitude", origin.lat_deg), ("origin longitude", origin.lon_deg),
                        ("origin altitude", origin.alt_m)):
        if not math.isfinite(value):
            raise ValueError(f"{name} is not finite")
    if ground_down_m is not None:
        if not math.isfinite(ground_down_m):
            raise ValueError("the ground's local altitude is not finite")
        return LocalFrame(plan_home, origin, float(ground_down_m), (0.0, 0.0),
                          "GPS_GLOBAL_ORIGIN + the ground under the vehicle")
    ground_amsl = home.alt_m if home is not None else plan_home.alt_amsl_m
    if not math.isfinite(ground_amsl):
        raise ValueError("home altitude is not finite")
    method = "GPS_GLOBAL_ORIGIN + HOME_POSITION" if home is not None else "GPS_GLOBAL_ORIGIN (no home)"
    return LocalFrame(plan_home, origin, float(origin.alt_m - ground_amsl), (0.0, 0.0), method)


def frame_from_here(plan_home: Home, plan_point_enu: ArrayLike, local_ned_now: ArrayLike,
                    ground_down_m: float | None = None) -> LocalFrame:
    """The mapping that puts ``plan_point_enu`` (a plan point on the ground, z = 0: typically below the
    start) horizontally at the vehicle's current local position: for a vehicle without a global origin that
    stands (or hovers) where the plan begins. Plan z = 0 is ``ground_down_m`` (the local D of the ground,
    e.g. its home's) if given, else the vehicle's own D: it stands on that ground."""
    p = np.asarray(plan_point_enu, dtype=np.float64).reshape(3)
    here = np.asarray(local_ned_now, dtype=np.float64).reshape(3)
    offset = (float(here[0] - p[1]), float(here[1] - p[0]))
    if ground_down_m is None:
        return LocalFrame(plan_home, None, float(here[2] + p[2]), offset, "vehicle position at the plan's start")
    return LocalFrame(plan_home, None, float(ground_down_m), offset,
                      "vehicle position above the plan's start + HOME_POSITION's local height")


def frame_from_home(plan_home: Home, home: GeoPoint, home_local_ned: ArrayLike) -> LocalFrame:
    """The mapping from the vehicle's home alone (no GPS_GLOBAL_ORIGIN): HOME_POSITION gives home both
    geodetically (where it is in the plan) and in the vehicle's local frame (x, y, z), which ties the two
    frames together; plan z = 0 is home's local D (home is the ground where the vehicle armed)."""
    local = np.asarray(home_local_ned, dtype=np.float64).reshape(3)
    values = (home.lat_deg, home.lon_deg, *local)
    if not all(math.isfinite(v) for v in values):
        raise ValueError("HOME_POSITION is not finite")
    in_plan = geodetic_to_enu(home.lat_deg, home.lon_deg, 0.0, plan_home)[0]
    offset = (float(local[0] - in_plan[1]), float(local[1] - in_plan[0]))
    return LocalFrame(plan_home, None, float(local[2]), offset, "HOME_POSITION (geodetic and local)")


def yaw_enu_to_ned_deg(yaw_enu_rad: ArrayLike) -> FloatArray:
    """ENU yaw (0 = east, counter-clockwise, radians) -> NED yaw (0 = north, clockwise, degrees in (-180, 180])."""
    deg = 90.0 - np.degrees(np.asarray(yaw_enu_rad, dtype=np.float64))
    wrapped = (deg + 180.0) % 360.0 - 180.0
    return np.where(np.isclose(wrapped, -180.0), 180.0, wrapped)
