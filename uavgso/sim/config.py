"""The simulated vehicle's parameters, and named profiles calibrated against real SITL autopilots.

A :class:`SimConfig` holds everything :class:`~uavgso.sim.vehicle.SimVehicle` needs: the clock
(``speedup``), where it stands, link rates, the position controller, the response lag, the motion limits
and the estimator-drift model (:mod:`uavgso.sim.dynamics` explains the model). Its defaults are the
**ideal** vehicle: no delay, no lag, no drift, so that it tracks setpoints within centimetres (what tests
of the protocol compare against). ``SimConfig.profile(name, **fields)`` starts from a named profile:

``ideal``
    the defaults (the vehicle every earlier version of uavgso simulated).
``px4-sih``
    PX4 main (July 2025), SIH quadrotor, default parameters, as measured on this machine (offboard
    position + velocity + acceleration setpoints at 20 Hz): it trails the setpoints by ~0.3 s and its own
    position estimate wanders 0.3-0.55 m around a fixed hover setpoint (``docs/simulated-vehicle.md``).
``ardupilot-sitl``
    ArduCopter 4.8-dev SITL, default parameters (GUIDED): it tracks within centimetres to a decimetre.

The profiles' numbers, and the figures they reproduce, are in ``docs/simulated-vehicle.md``;
``benchmarks/calibrate_sim.py`` measures them again.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from ..autopilot.params import SITL_DEFAULTS
from ..mission.items import GeoPoint

#: Profile names; ``auto`` (CLI only) picks the one that matches the autopilot flavour.
PROFILES = ("ideal", "px4-sih", "ardupilot-sitl")
AUTO_PROFILE = "auto"

#: The realistic profile of each autopilot flavour (the default of ``fake-autopilot --sim`` and ``demo``).
DEFAULT_PROFILE = {"px4": "px4-sih", "ardupilot": "ardupilot-sitl"}

_PROFILE_FIELDS: dict[str, dict[str, Any]] = {
    "ideal": {},
    "px4-sih": {
        # position loop (MPC_XY_P, MPC_Z_P) and velocity loop (MPC_XY_VEL_P_ACC, MPC_Z_VEL_P_ACC)
        "position_gain": 0.95, "position_gain_z": 1.0, "velocity_gain": 1.8, "velocity_gain_z": 4.0,
        # speeds: MPC_XY_VEL_MAX, MPC_Z_VEL_MAX_UP/DN. Offboard setpoints bypass PX4's own trajectory
        # generator (MPC_ACC_HOR 3, MPC_JERK_AUTO 4 shape AUTO modes only, and are published below for the
        # ground station to read): the loop is limited by the tilt (MPC_TILTMAX_AIR 45 deg) and the
        # attitude rate (MC_PITCHRATE_MAX 220 deg/s, about 35 m/s^3 at hover thrust)
        "max_speed_m_s": 12.0, "max_climb_m_s": 3.0, "max_descent_m_s": 1.5, "max_accel_m_s2": 6.0,
        "max_jerk_m_s3": 35.0,
        # response: setpoints act 0.22 s late (best-shift lag 0.25-0.35 s with feed-forward, 1.25-1.35 s =
        # delay + 1 / MPC_XY_P without); the achieved acceleration follows the command within 0.1 s
        "setpoint_delay_s": 0.22, "accel_time_constant_s": 0.1,
        # estimator drift (calibrated: hover wander, line distance, truth offset; docs/simulated-vehicle.md)
        "drift_velocity_sigma_m_s": 0.14, "drift_velocity_sigma_z_m_s": 0.06, "drift_velocity_tau_s": 4.0,
        "drift_speed_gain_s_m": 1.6,
        "drift_position_sigma_m": 0.35, "drift_position_sigma_z_m": 0.45, "drift_position_tau_s": 30.0,
        "drift_ground_gain": 16.0, "drift_ground_height_m": 1.2,
        "liftoff_jump_m": 1.5, "liftoff_jump_tau_s": 4.0,
        "climb_speed_m_s": 1.5, "land_speed_m_s": 0.7, "cruise_speed_m_s": 5.0,
        # a takeoff is done within NAV_MC_ALT_RAD (0.8 m) of its altitude: a drifting estimate need not hit it
        "arrival_tolerance_m": 0.8,
        "params": SITL_DEFAULTS["px4"],
    },
    "ardupilot-sitl": {
        # PSC_NE_POS_P, PSC_NE_VEL_P; vertically ArduCopter's long-standing defaults (position 1, velocity 5)
        "position_gain": 1.0, "position_gain_z": 1.0, "velocity_gain": 2.0, "velocity_gain_z": 5.0,
        # speeds: WP_SPD, WP_SPD_UP/DN (WP_ACC 2.5, PSC_JERK_NE 5 shape ArduPilot's own paths and are
        # published for the ground station); the loop is limited by the lean angle (ANGLE_MAX 30 deg)
        "max_speed_m_s": 10.0, "max_climb_m_s": 2.5, "max_descent_m_s": 1.5, "max_accel_m_s2": 5.0,
        "max_jerk_m_s3": 35.0,
        # calibrated on the Map 1 flight (time error RMS 0.07 / max 0.19 m, path RMS 0.035 / max 0.13 m)
        "setpoint_delay_s": 0.08, "accel_time_constant_s": 0.05,
        "drift_velocity_sigma_m_s": 0.026, "drift_velocity_sigma_z_m_s": 0.022, "drift_velocity_tau_s": 4.0,
        "drift_speed_gain_s_m": 0.5,
        "drift_position_sigma_m": 0.05, "drift_position_sigma_z_m": 0.05, "drift_position_tau_s": 20.0,
        "climb_speed_m_s": 2.5, "land_speed_m_s": 0.5, "cruise_speed_m_s": 5.0,
        "arrival_tolerance_m": 0.2,
        "params": SITL_DEFAULTS["ardupilot"],
    },
}


@dataclass(frozen=True, slots=True)
class SimConfig:
    """The simulated vehicle's parameters; speeds and accelerations in m/s and m/s^2, times in vehicle seconds.

    ``spawn`` is where it stands on the ground (default: home), ``origin`` its local NED origin and
    GPS_GLOBAL_ORIGIN (default: home); ``global_origin=False`` withholds GPS_GLOBAL_ORIGIN (a vehicle without
    a global fix, e.g. indoors: only its HOME_POSITION and local position tell where it is);
    ``stated_accuracy_m`` the position accuracy it states in ESTIMATOR_STATUS (None: it sends none, as
    ArduPilot); ``physics_hz`` and ``telemetry_hz`` are wall rates.

    Controller: ``position_gain`` / ``velocity_gain`` (1/s) horizontally, ``*_z`` vertically (None: the
    horizontal value). Limits: ``max_speed_m_s`` (any direction), ``max_climb_m_s`` / ``max_descent_m_s``
    (vertical), ``max_accel_m_s2``, ``max_jerk_m_s3`` (of the commanded acceleration). Response:
    ``setpoint_delay_s`` (offboard setpoints act this much later), ``accel_time_constant_s`` (first-order
    lag of the achieved acceleration behind the commanded one). Estimator drift (the vehicle's estimate
    minus the truth, :mod:`uavgso.sim.dynamics`; zero sigmas turn it off): ``drift_velocity_*`` a
    Gauss-Markov velocity bias (sigma, time constant) whose innovations grow by ``1 +
    drift_speed_gain_s_m * horizontal speed`` and, vertically, by ``1 + drift_ground_gain * exp(-(height /
    drift_ground_height_m)^2)``; ``drift_position_*`` a Gauss-Markov position bias; ``drift_smooth_s``
    the low-pass both go through; ``liftoff_jump_m`` / ``liftoff_jump_tau_s`` a height-estimate jump at
    liftoff (60-100 % of it, random sign) and the time constant it then decays with. ``seed`` seeds the
    drift (a ``numpy.random.Generator`` passed to SimVehicle overrides it). ``params`` are extra entries
    of the vehicle's parameter table (name, value), e.g. its limits. ``arrival_tolerance_m``: how close (m)
    the estimate must come to a takeoff altitude (and, at least, to RTL's and LAND's targets) for the mode
    logic to move on.
    """

    speedup: float = 1.0
    spawn: GeoPoint | None = None
    origin: GeoPoint | None = None
    global_origin: bool = True
    stated_accuracy_m: float | None = None
    physics_hz: float = 100.0
    telemetry_hz: float = 30.0
    max_speed_m_s: float = 10.0
    max_accel_m_s2: float = 6.0
    position_gain: float = 3.0
    velocity_gain: float = 12.0
    climb_speed_m_s: float = 1.5
    land_speed_m_s: float = 1.5
    cruise_speed_m_s: float = 5.0
    rtl_speed_m_s: float = 5.0
    rtl_alt_m: float = 10.0
    yaw_rate_deg_s: float = 180.0
    guided_target_timeout_s: float = 3.0
    disarm_after_landing_s: float = 0.5
    profile_name: str = "ideal"
    position_gain_z: float | None = None
    velocity_gain_z: float | None = None
    max_climb_m_s: float = math.inf
    max_descent_m_s: float = math.inf
    max_jerk_m_s3: float = math.inf
    setpoint_delay_s: float = 0.0
    accel_time_constant_s: float = 0.0
    drift_velocity_sigma_m_s: float = 0.0
    drift_velocity_sigma_z_m_s: float = 0.0
    drift_velocity_tau_s: float = 4.0
    drift_speed_gain_s_m: float = 0.0
    drift_position_sigma_m: float = 0.0
    drift_position_sigma_z_m: float = 0.0
    drift_position_tau_s: float = 20.0
    drift_smooth_s: float = 1.0
    drift_ground_gain: float = 0.0
    drift_ground_height_m: float = 1.2
    liftoff_jump_m: float = 0.0
    liftoff_jump_tau_s: float = 4.0
    arrival_tolerance_m: float = 0.05
    seed: int = 0
    params: tuple[tuple[str, float], ...] = ()

    def __post_init__(self) -> None:
        for name in ("speedup", "physics_hz", "telemetry_hz", "max_speed_m_s", "max_accel_m_s2", "max_climb_m_s",
                     "max_descent_m_s", "max_jerk_m_s3", "drift_velocity_tau_s", "drift_position_tau_s",
                     "drift_ground_height_m", "liftoff_jump_tau_s", "arrival_tolerance_m"):
            value = getattr(self, name)
            if not value > 0 or math.isnan(value) or (math.isinf(value) and name not in _MAY_BE_INFINITE):
                raise ValueError(f"{name} must be positive, got {value}")
        for name in ("setpoint_delay_s", "accel_time_constant_s", "drift_velocity_sigma_m_s",
                     "drift_velocity_sigma_z_m_s", "drift_speed_gain_s_m", "drift_position_sigma_m",
                     "drift_position_sigma_z_m", "drift_ground_gain", "liftoff_jump_m", "drift_smooth_s"):
            value = getattr(self, name)
            if not (value >= 0 and math.isfinite(value)):
                raise ValueError(f"{name} must be a finite number >= 0, got {value}")

    @classmethod
    def profile(cls, name: str, **fields: Any) -> "SimConfig":
        """The named profile (``ideal``, ``px4-sih``, ``ardupilot-sitl``), with ``fields`` on top."""
        if name not in _PROFILE_FIELDS:
            raise ValueError(f"unknown simulated-vehicle profile {name!r} (one of {', '.join(PROFILES)})")
        return cls(**{"profile_name": name, **_PROFILE_FIELDS[name], **fields})

    def replace(self, **fields: Any) -> "SimConfig":
        """A copy with ``fields`` changed."""
        return dataclasses.replace(self, **fields)

    @property
    def kp_z(self) -> float:
        return self.position_gain if self.position_gain_z is None else self.position_gain_z

    @property
    def kv_z(self) -> float:
        return self.velocity_gain if self.velocity_gain_z is None else self.velocity_gain_z

    @property
    def drifts(self) -> bool:
        """Whether the estimate ever differs from the truth."""
        return any(v > 0 for v in (self.drift_velocity_sigma_m_s, self.drift_velocity_sigma_z_m_s,
                                   self.drift_position_sigma_m, self.drift_position_sigma_z_m, self.liftoff_jump_m))


_MAY_BE_INFINITE = frozenset({"max_climb_m_s", "max_descent_m_s", "max_jerk_m_s3"})


def resolve_profile(name: str, autopilot: str) -> str:
    """A profile name, with ``auto`` meaning the realistic profile of ``autopilot``."""
    if name == AUTO_PROFILE:
        return DEFAULT_PROFILE[autopilot]
    if name not in _PROFILE_FIELDS:
        raise ValueError(f"unknown simulated-vehicle profile {name!r} (one of {AUTO_PROFILE}, {', '.join(PROFILES)})")
    return name
