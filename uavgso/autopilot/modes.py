"""Flight-mode numbers of PX4 and ArduPilot Copter, by name, and how they travel in MAVLink.

PX4 packs its mode into ``HEARTBEAT.custom_mode`` as main mode in bits 16-23 and sub mode in bits
24-31; ``MAV_CMD_DO_SET_MODE`` carries them as param2 (main) and param3 (sub). ArduPilot uses one
number per mode, in custom_mode and in param2. In both, param1 is the base mode with
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED (1), plus MAV_MODE_FLAG_SAFETY_ARMED (128) when armed (what MAVSDK
sends). Names are PX4's ``MAIN`` or ``AUTO.SUB`` and ArduPilot's upper-case mode names.

Pure data and arithmetic: shared by the offboard backends and the simulated vehicle.
"""

from __future__ import annotations

from dataclasses import dataclass

from .mavlink import MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, MAV_MODE_FLAG_SAFETY_ARMED


PX4_MAIN = {"MANUAL": 1, "ALTCTL": 2, "POSCTL": 3, "AUTO": 4, "ACRO": 5, "OFFBOARD": 6, "STABILIZED": 7,
            "RATTITUDE": 8}
PX4_AUTO_SUB = {"READY": 1, "TAKEOFF": 2, "LOITER": 3, "MISSION": 4, "RTL": 5, "LAND": 6, "FOLLOW_TARGET": 8,
                "PRECLAND": 9}
ARDUPILOT_COPTER = {"STABILIZE": 0, "ACRO": 1, "ALT_HOLD": 2, "AUTO": 3, "GUIDED": 4, "LOITER": 5, "RTL": 6,
                    "CIRCLE": 7, "LAND": 9, "DRIFT": 11, "SPORT": 13, "FLIP": 14, "AUTOTUNE": 15,
                    "POSHOLD": 16, "BRAKE": 17, "THROW": 18, "SMART_RTL": 21}

#: The mode each role means on each autopilot.
_ROLES = {
    "px4": {"offboard": "OFFBOARD", "hold": "AUTO.LOITER", "brake": "AUTO.LOITER", "mission": "AUTO.MISSION",
            "takeoff": "AUTO.TAKEOFF", "rtl": "AUTO.RTL", "land": "AUTO.LAND"},
    # ArduPilot's LOITER follows the pilot's throttle: with no RC (or the stick low) it descends and lands,
    # as seen on SITL at the end of a flight, into whatever is below. BRAKE holds position without a pilot.
    "ardupilot": {"offboard": "GUIDED", "hold": "BRAKE", "brake": "BRAKE", "mission": "AUTO",
                  "takeoff": "GUIDED", "rtl": "RTL", "land": "LAND"},
}


@dataclass(frozen=True, slots=True)
class FlightMode:
    """One mode of one autopilot: its name and the numbers that select it."""

    autopilot: str
    name: str
    custom_mode: int  # as in HEARTBEAT.custom_mode
    param2: int  # MAV_CMD_DO_SET_MODE param2 (PX4 main mode, ArduPilot mode number)
    param3: int  # MAV_CMD_DO_SET_MODE param3 (PX4 sub mode; 0 for ArduPilot)

    def set_mode_params(self, armed: bool) -> tuple[float, float, float]:
        """param1..3 of MAV_CMD_DO_SET_MODE (param1: custom-mode flag, plus the armed flag as MAVSDK sends it)."""
        base = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
        return float(base), float(self.param2), float(self.param3)


def _check_autopilot(autopilot: str) -> None:
    if autopilot not in _ROLES:
        raise ValueError(f"unknown autopilot {autopilot!r} (px4 or ardupilot)")


def px4_custom_mode(main: int, sub: int = 0) -> int:
    """HEARTBEAT.custom_mode of a PX4 main/sub mode."""
    return ((main & 0xFF) << 16) | ((sub & 0xFF) << 24)


def flight_mode(autopilot: str, name: str) -> FlightMode:
    """The mode called ``name`` ("OFFBOARD", "AUTO.LOITER", "GUIDED", ...), or ValueError."""
    _check_autopilot(autopilot)
    key = name.strip().upper()
    if autopilot == "px4":
        main_name, _, sub_name = key.partition(".")
        if main_name not in PX4_MAIN or (sub_name and (main_name != "AUTO" or sub_name not in PX4_AUTO_SUB)):
            raise ValueError(f"unknown PX4 mode {name!r}")
        main, sub = PX4_MAIN[main_name], PX4_AUTO_SUB.get(sub_name, 0)
        return FlightMode("px4", key, px4_custom_mode(main, sub), main, sub)
    if key not in ARDUPILOT_COPTER:
        raise ValueError(f"unknown ArduPilot Copter mode {name!r}")
    number = ARDUPILOT_COPTER[key]
    return FlightMode("ardupilot", key, number, number, 0)


def mode_for_role(autopilot: str, role: str) -> FlightMode:
    """The mode that plays ``role`` (offboard, hold, brake, mission, takeoff, rtl, land) on ``autopilot``."""
    _check_autopilot(autopilot)
    return flight_mode(autopilot, _ROLES[autopilot][role])


def mode_from_heartbeat(autopilot: str, custom_mode: int) -> str:
    """The name of the mode in HEARTBEAT.custom_mode (``"MODE 12345"`` when unknown)."""
    _check_autopilot(autopilot)
    if autopilot == "px4":
        main, sub = (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF
        main_name = next((k for k, v in PX4_MAIN.items() if v == main), None)
        if main_name is None:
            return f"MODE {custom_mode}"
        if main_name != "AUTO":
            return main_name
        sub_name = next((k for k, v in PX4_AUTO_SUB.items() if v == sub), None)
        return f"AUTO.{sub_name}" if sub_name else f"AUTO.{sub}"
    return next((k for k, v in ARDUPILOT_COPTER.items() if v == custom_mode), f"MODE {custom_mode}")


def mode_from_command(autopilot: str, param2: float, param3: float) -> FlightMode | None:
    """The mode a MAV_CMD_DO_SET_MODE asks for (None if the numbers name no known mode)."""
    _check_autopilot(autopilot)
    if autopilot == "px4":
        name = mode_from_heartbeat("px4", px4_custom_mode(int(param2), int(param3) if int(param2) == 4 else 0))
    else:
        name = mode_from_heartbeat("ardupilot", int(param2))
    if name.startswith("MODE ") or name.startswith("AUTO.") and name[5:].isdigit():
        return None
    return flight_mode(autopilot, name)


#: Modes in which the vehicle holds its position by itself (what a safe stop may end in).
_HOLDING = {"px4": frozenset({"AUTO.LOITER", "POSCTL"}), "ardupilot": frozenset({"LOITER", "BRAKE", "POSHOLD"})}


def is_offboard(autopilot: str, name: str) -> bool:
    """Whether ``name`` is the mode that follows external setpoints (PX4 OFFBOARD, ArduPilot GUIDED)."""
    return name == mode_for_role(autopilot, "offboard").name


def is_holding(autopilot: str, name: str) -> bool:
    """Whether ``name`` is a position-holding mode (PX4 Hold or Position, ArduPilot LOITER, BRAKE, POSHOLD)."""
    _check_autopilot(autopilot)
    return name in _HOLDING[autopilot]


#: PX4 modes from which arming is refused or pointless before a takeoff (unknown included).
_PX4_NOT_ARMABLE = frozenset({"OFFBOARD", "AUTO.RTL", "AUTO.LAND", "AUTO.MISSION", "AUTO.TAKEOFF", ""})


def needs_mode_before_arming(autopilot: str, name: str) -> bool:
    """Whether a vehicle in mode ``name`` must change mode before arming for a takeoff (PX4: to Hold;
    ArduPilot: to GUIDED, the only mode its takeoff command works in)."""
    _check_autopilot(autopilot)
    if autopilot == "px4":
        return name in _PX4_NOT_ARMABLE
    return name != "GUIDED"
