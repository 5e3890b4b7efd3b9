"""Everything the fake autopilot knows about its vehicle, in one dataclass.

Today that is identity, home, the stored mission/fence/rally lists and the current item; the mode
and status fields are what HEARTBEAT reports. A simulated vehicle (arming, modes, offboard setpoints,
flying the mission in AUTO) adds its fields here and its message handlers to the fake's tables.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

from ..autopilot import mavlink as c
from ..mission.items import GeoPoint, MavCmd, MavFrame, MissionItem, MissionType

#: PX4 SITL's default home (Zurich), used unless another is given.
DEFAULT_HOME = GeoPoint(47.397742, 8.545594, 488.0)

AUTOPILOT_IDS = {"px4": c.MAV_AUTOPILOT_PX4, "ardupilot": c.MAV_AUTOPILOT_ARDUPILOTMEGA}


def _empty_lists() -> dict[int, tuple[MissionItem, ...]]:
    return {MissionType.MISSION: (), MissionType.FENCE: (), MissionType.RALLY: ()}


@dataclass(slots=True)
class VehicleState:
    """The fake vehicle: ``autopilot`` is ``"px4"`` or ``"ardupilot"`` (the flavour of its protocol)."""

    autopilot: str = "px4"
    system_id: int = 1
    component_id: int = c.MAV_COMP_ID_AUTOPILOT1
    mav_type: int = c.MAV_TYPE_QUADROTOR
    home: GeoPoint = DEFAULT_HOME
    #: Home in the vehicle's local NED frame (HOME_POSITION x, y, z).
    home_local_ned: tuple[float, float, float] = (0.0, 0.0, 0.0)
    lists: dict[int, tuple[MissionItem, ...]] = field(default_factory=_empty_lists)
    current_seq: int = 0
    base_mode: int = c.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    custom_mode: int = 0
    system_status: int = c.MAV_STATE_STANDBY
    boot_monotonic_s: float = field(default_factory=time.monotonic)
    #: Vehicle seconds per wall second (a sped-up simulation runs its clock faster; 1 = real time).
    time_scale: float = 1.0

    def __post_init__(self) -> None:
        if self.autopilot not in AUTOPILOT_IDS:
            raise ValueError(f"unknown autopilot flavour {self.autopilot!r} (px4 or ardupilot)")

    @property
    def mav_autopilot(self) -> int:
        """HEARTBEAT.autopilot: 12 for PX4, 3 for ArduPilot."""
        return AUTOPILOT_IDS[self.autopilot]

    @property
    def home_at_seq0(self) -> bool:
        """ArduPilot keeps home as mission item 0."""
        return self.autopilot == "ardupilot"

    def time_boot_s(self) -> float:
        """Vehicle seconds since boot (``time_scale`` times the wall seconds)."""
        return (time.monotonic() - self.boot_monotonic_s) * self.time_scale

    def time_boot_ms(self) -> int:
        return int(self.time_boot_s() * 1000) & 0xFFFFFFFF

    def home_item(self) -> MissionItem:
        """Home as ArduPilot returns it at seq 0: NAV_WAYPOINT, frame GLOBAL, AMSL altitude."""
        return MissionItem(seq=0, frame=MavFrame.GLOBAL, command=MavCmd.NAV_WAYPOINT, param1=0.0, param2=0.0,
                           param3=0.0, param4=0.0, x=round(self.home.lat_deg * 1e7),
                           y=round(self.home.lon_deg * 1e7), z=float(self.home.alt_m), current=0, autocontinue=1)

    def readable_list(self, mission_type: int) -> tuple[MissionItem, ...]:
        """A list as a download returns it (ArduPilot: seq 0 is the actual home; a cleared list is empty)."""
        items = self.lists.get(mission_type, ())
        if mission_type == MissionType.MISSION and self.home_at_seq0 and items:
            return (self.home_item(), *items[1:])
        return items

    def store(self, mission_type: int, items: tuple[MissionItem, ...]) -> None:
        """Replace a list (at once, as PX4 does when the last item arrives); resets the current item."""
        self.lists[mission_type] = items
        if mission_type == MissionType.MISSION:
            self.current_seq = 1 if self.home_at_seq0 and len(items) > 1 else 0
