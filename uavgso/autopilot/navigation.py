"""How PX4 and ArduPilot Copter fly a mission's waypoints, and the mission form that keeps the flown curve clear.

This is the one place for per-autopilot facts about AUTO waypoint navigation. Each fact was read in the
autopilot's source and checked on the SITL bundles the tests use (PX4 main of July 2025 with the SIH
quadrotor; ArduCopter 4.8-dev of April 2026); see docs/auto-flight.md for the measurements.

PX4 (multicopter, Mission mode)
  * NAV_WAYPOINT param2 > 0 is the horizontal acceptance radius (else ``NAV_ACC_RAD``, 2 m by default);
    the vertical one is ``NAV_MC_ALT_RAD`` (0.8 m), for every item, NAV_TAKEOFF included. With
    param1 (hold time) = 0 and a next waypoint, the vehicle turns as soon as it is inside those radii, on
    a curve that cuts the corner by up to the radius (the jerk-limited ``MPC_*`` trajectory rounds it);
    with param1 > 0 it stops at the waypoint and holds its setpoint there for param1 s (fractions allowed).
  * param4 is the yaw at the waypoint (degrees); NaN means ``MPC_YAW_MODE`` (face the next waypoint),
    which spins a vehicle holding at a waypoint it wanders around, and with ``MIS_YAW_TMT`` = -1 (the
    default) the vehicle waits at each waypoint for that heading. A fixed yaw avoids both.
  * NAV_TAKEOFF climbs where the vehicle stands to the item's altitude and then heads for the item's
    latitude/longitude: a takeoff item away from the vehicle is a diagonal flight at low height.
  * DO_CHANGE_SPEED param2 sets the horizontal cruise speed (``MPC_XY_CRUISE``, 5 m/s by default) for
    the rest of the mission, whatever its speed type (param1): vertical speeds stay ``MPC_Z_V_AUTO_UP/DN``
    (3 and 1.5 m/s). Stopping from a 3 m/s climb the SIH quad overshot the waypoint by 0.5-0.85 m; a stop
    1 m before the end of each leg keeps that overshoot on the leg and makes the last metre slow.
  * A launch point outside the uploaded geofence is a breach at takeoff (``GF_ACTION``, Hold by default).
  * MISSION_ITEM_REACHED can be skipped for an item that completes in the same cycle as the next one (the
    goal waypoint before RTL): progress is also taken from MISSION_CURRENT.
  * RTL climbs to ``RTL_RETURN_ALT`` (30 m in the SIH airframe) before it returns, and lands at home.
  * Relative altitudes (MAV_FRAME_GLOBAL_RELATIVE_ALT) are turned into AMSL ones through the home altitude,
    which this PX4 moves in flight: on the SIH its home altitude (and GLOBAL_POSITION_INT.relative_alt
    with it) jumped by up to +-1.5 m every few seconds while the estimate (``alt``, LOCAL_POSITION_NED) stayed
    smooth, and the mission's altitude setpoints jumped with it (flown up to 3.4 m off). Items with AMSL
    altitudes (MAV_FRAME_GLOBAL) held their setpoints exactly, so PX4 flights use them: the vehicle's own
    altitude estimate on the ground before arming is plan height 0.

ArduPilot Copter
  * NAV_WAYPOINT param1 is a delay in whole seconds (stored as an integer: 0.5 reads back as 0); > 0 makes
    the vehicle stop at the waypoint (its S-curve ends at rest there), 0 makes it a "fast waypoint" that
    is blended into the next leg inside ``WPNAV_RADIUS``. param2 (acceptance radius), param3 and param4
    (yaw) are not stored by Copter (read back as 0): ``WPNAV_RADIUS`` and ``WP_YAW_BEHAVIOR`` decide.
  * NAV_TAKEOFF ignores latitude/longitude: it climbs where the vehicle stands, at least 1 m.
  * Items are stored in a plain form (:mod:`uavgso.autopilot.profiles` has the table): frames 5/6/11 come
    back as 0/3/10, NaN params as 0, altitudes in centimetres.
  * RTL climbs to ``RTL_ALT`` (15 m by default) before it returns.

Both: the mission's horizontal speed is capped by ``cruise_speed_m_s``; a hold at every turning waypoint
turns each corner into a stop, so the flown track follows the straight legs and what remains is the
vehicle's own tracking and position-estimate error, which the corridor must cover.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class WaypointNavigation:
    """What one autopilot does with a mission's navigation items, and the choices that keep its flown track
    on the straight legs (see the module docstring for the facts behind each field).

    ``hold_s`` is the hold time (param1) at every turning waypoint; ``acceptance_m`` the radius (param2)
    where the autopilot honours it (else None: its own parameter ``acceptance_param`` decides);
    ``fixed_yaw`` whether param4 is honoured and set to a fixed heading (the heading at takeoff, so the
    vehicle never turns); ``takeoff_climbs_in_place`` whether NAV_TAKEOFF ignores its latitude/longitude.
    """

    autopilot: str
    hold_s: float
    acceptance_m: float | None
    acceptance_param: str
    vertical_acceptance_param: str | None
    fixed_yaw: bool
    whole_second_holds: bool
    takeoff_climbs_in_place: bool
    rtl_altitude_param: str
    rtl_altitude_scale: float  # parameter units per metre
    absolute_altitudes: bool  # AMSL altitudes (MAV_FRAME_GLOBAL_INT) instead of relative ones
    approach_stop_m: float | None  # a stop this far before each corner on a longer leg (None: none)

    def waypoint_params(self, yaw_deg: float) -> tuple[float, float, float, float]:
        """param1..4 of a NAV_WAYPOINT at a turning point."""
        hold = float(math.ceil(self.hold_s)) if self.whole_second_holds else float(self.hold_s)
        acceptance = self.acceptance_m if self.acceptance_m is not None else 0.0
        return hold, acceptance, 0.0, yaw_deg if self.fixed_yaw else math.nan


PX4_NAVIGATION = WaypointNavigation(
    autopilot="px4", hold_s=1.0, acceptance_m=0.3, acceptance_param="NAV_ACC_RAD",
    vertical_acceptance_param="NAV_MC_ALT_RAD", fixed_yaw=True, whole_second_holds=False,
    takeoff_climbs_in_place=False, rtl_altitude_param="RTL_RETURN_ALT", rtl_altitude_scale=1.0,
    absolute_altitudes=True, approach_stop_m=1.0)
ARDUPILOT_NAVIGATION = WaypointNavigation(
    autopilot="ardupilot", hold_s=1.0, acceptance_m=None, acceptance_param="WPNAV_RADIUS",
    vertical_acceptance_param=None, fixed_yaw=False, whole_second_holds=True,
    takeoff_climbs_in_place=True, rtl_altitude_param="RTL_ALT", rtl_altitude_scale=100.0,
    absolute_altitudes=False, approach_stop_m=None)

NAVIGATION = {n.autopilot: n for n in (PX4_NAVIGATION, ARDUPILOT_NAVIGATION)}


def navigation_for(autopilot: str) -> WaypointNavigation:
    """The facts and choices for ``autopilot`` ("px4" or "ardupilot")."""
    try:
        return NAVIGATION[autopilot.strip().lower()]
    except (KeyError, AttributeError):
        raise ValueError(f"unknown autopilot {autopilot!r} (px4 or ardupilot)") from None
