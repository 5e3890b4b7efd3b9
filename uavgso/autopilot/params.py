"""Parameter names, units and defaults that differ between PX4 and ArduPilot Copter.

:data:`MOTION_LIMITS` is where a ground station reads the vehicle's own motion limits (first match wins;
PX4 in m/s and m/s^2; ArduPilot 4.7+ renamed its WPNAV_* parameters in cm/s to WP_* in m/s, and both forms
are read):

============== ================= ================================
limit          PX4               ArduPilot (Copter)
============== ================= ================================
horizontal     MPC_XY_VEL_MAX    WP_SPD, WPNAV_SPEED (cm/s)
climb          MPC_Z_VEL_MAX_UP  WP_SPD_UP, WPNAV_SPEED_UP (cm/s)
descent        MPC_Z_VEL_MAX_DN  WP_SPD_DN, WPNAV_SPEED_DN (cm/s)
acceleration   MPC_ACC_HOR       WP_ACC, WPNAV_ACCEL (cm/s^2)
vertical acc.  MPC_ACC_UP_MAX,   WP_ACC_Z, WPNAV_ACCEL_Z (cm/s^2)
               MPC_ACC_DOWN_MAX
jerk           MPC_JERK_AUTO     PSC_JERK_NE, PSC_JERK_XY
============== ================= ================================

:data:`DEFAULTS` are the defaults of the parameters the simulated vehicle's mode logic reads,
:data:`SITL_DEFAULTS` the motion parameters as read from the SITL autopilots the simulated profiles copy;
:func:`cruise_speed_m_s` and :func:`acceptance_radius_m` read a mission's speed and a waypoint's acceptance
radius from a parameter table, in each autopilot's units.
"""

from __future__ import annotations

from collections.abc import Mapping

#: (parameter, scale to SI) candidates per limit and autopilot, first found wins.
MOTION_LIMITS: dict[str, dict[str, tuple[tuple[str, float], ...]]] = {
    "px4": {"horizontal_m_s": (("MPC_XY_VEL_MAX", 1.0),), "climb_m_s": (("MPC_Z_VEL_MAX_UP", 1.0),),
            "descent_m_s": (("MPC_Z_VEL_MAX_DN", 1.0),), "accel_m_s2": (("MPC_ACC_HOR", 1.0),),
            "accel_up_m_s2": (("MPC_ACC_UP_MAX", 1.0),), "accel_down_m_s2": (("MPC_ACC_DOWN_MAX", 1.0),),
            "jerk_m_s3": (("MPC_JERK_AUTO", 1.0),)},
    "ardupilot": {"horizontal_m_s": (("WP_SPD", 1.0), ("WPNAV_SPEED", 0.01)),
                  "climb_m_s": (("WP_SPD_UP", 1.0), ("WPNAV_SPEED_UP", 0.01)),
                  "descent_m_s": (("WP_SPD_DN", 1.0), ("WPNAV_SPEED_DN", 0.01)),
                  "accel_m_s2": (("WP_ACC", 1.0), ("WPNAV_ACCEL", 0.01)),
                  "accel_up_m_s2": (("WP_ACC_Z", 1.0), ("WPNAV_ACCEL_Z", 0.01)),
                  "accel_down_m_s2": (("WP_ACC_Z", 1.0), ("WPNAV_ACCEL_Z", 0.01)),
                  "jerk_m_s3": (("PSC_JERK_NE", 1.0), ("PSC_JERK_XY", 1.0))},
}

#: The defaults of the parameters the simulated vehicle's mode logic reads (its table before a profile's own).
DEFAULTS = {"px4": {"MIS_TAKEOFF_ALT": 2.5, "COM_OF_LOSS_T": 1.0, "NAV_ACC_RAD": 2.0, "MPC_XY_CRUISE": 5.0},
            "ardupilot": {"WPNAV_SPEED": 500.0, "WPNAV_RADIUS": 200.0, "RTL_ALT": 1000.0, "PILOT_TKOFF_ALT": 0.0}}

# PX4 main (July 2025) defaults, as read from the SIH SITL: MPC_* limits and gains (and the takeoff speed).
_PX4_SITL = (("MPC_XY_VEL_MAX", 12.0), ("MPC_Z_VEL_MAX_UP", 3.0), ("MPC_Z_VEL_MAX_DN", 1.5),
             ("MPC_ACC_HOR", 3.0), ("MPC_ACC_UP_MAX", 4.0), ("MPC_ACC_DOWN_MAX", 3.0), ("MPC_JERK_AUTO", 4.0),
             ("MPC_XY_P", 0.95), ("MPC_Z_P", 1.0), ("MPC_XY_VEL_P_ACC", 1.8), ("MPC_Z_VEL_P_ACC", 4.0),
             ("MPC_TKO_SPEED", 1.5))
# ArduCopter 4.8-dev defaults, as read from the SITL (4.7+ names, m/s): WP_* limits, PSC_* gains.
_ARDUPILOT_SITL = (("WP_SPD", 10.0), ("WP_SPD_UP", 2.5), ("WP_SPD_DN", 1.5), ("WP_ACC", 2.5), ("WP_ACC_Z", 1.0),
                   ("PSC_JERK_NE", 5.0), ("PSC_NE_POS_P", 1.0), ("PSC_NE_VEL_P", 2.0))
#: The motion parameters of each SITL autopilot, (name, value), as the simulated profiles publish them.
SITL_DEFAULTS = {"px4": _PX4_SITL, "ardupilot": _ARDUPILOT_SITL}


def cruise_speed_m_s(autopilot: str, values: Mapping[str, float], default_m_s: float) -> float:
    """The mission speed the parameters set (PX4 MPC_XY_CRUISE in m/s, ArduPilot WPNAV_SPEED in cm/s)."""
    if autopilot == "px4":
        return values.get("MPC_XY_CRUISE", default_m_s)
    return values.get("WPNAV_SPEED", default_m_s * 100.0) / 100.0


def acceptance_radius_m(autopilot: str, values: Mapping[str, float], param2: float) -> float:
    """A waypoint's acceptance radius: its param2, or when 0 the parameter's (PX4 NAV_ACC_RAD in m,
    ArduPilot WPNAV_RADIUS in cm)."""
    if param2 > 0:
        return float(param2)
    if autopilot == "px4":
        return values.get("NAV_ACC_RAD", 2.0)
    return values.get("WPNAV_RADIUS", 200.0) / 100.0
