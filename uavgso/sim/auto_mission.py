"""The stored mission, flown in AUTO by the simulated vehicle.

NAV_TAKEOFF (climb above where the segment starts), NAV_WAYPOINT / NAV_LOITER_TIME / NAV_LOITER_UNLIM
(acceptance radius = param2, or the autopilot's parameter when 0; hold time = param1), DO_CHANGE_SPEED,
NAV_LAND (fly above it, then LAND) and NAV_RETURN_TO_LAUNCH (RTL), with MISSION_CURRENT and
MISSION_ITEM_REACHED as each item is done. A command the simulation does not model is skipped. PX4 ends a
finished mission in Hold (AUTO.LOITER); ArduPilot holds where it is, in AUTO.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from ..autopilot import modes as m
from ..autopilot.params import acceptance_radius_m
from ..mission.items import MavCmd, MavFrame, MissionItem, MissionType
from .dynamics import Target, Vec, norm, sub

if TYPE_CHECKING:
    from .vehicle import SimVehicle


class MissionRunner:
    """Progress through the stored mission in AUTO (one per vehicle)."""

    def __init__(self, vehicle: "SimVehicle", speed_m_s: float) -> None:
        self.v = vehicle
        self.started = False
        self.segment_start: Vec | None = None
        self.arrived_s: float | None = None  # when the current waypoint was reached (for its hold time)
        self.speed_m_s = speed_m_s

    def enter(self) -> None:
        """The vehicle entered its mission mode: PX4 flies on at once when armed, ArduPilot once airborne."""
        v = self.v
        self.started = v.armed and (v.autopilot == "px4" or not v.physics.landed)
        self.segment_start = v.position_ned
        self.arrived_s = None

    def items(self) -> tuple[MissionItem, ...]:
        return self.v.state.lists.get(MissionType.MISSION, ())

    def _item_ned(self, item: MissionItem) -> Vec:
        v = self.v
        if item.frame in (MavFrame.GLOBAL, MavFrame.GLOBAL_INT):  # AMSL
            alt = float(item.z)
        else:  # relative to home (3, 6) and, simplified, terrain frames
            alt = v.state.home.alt_m + float(item.z)
        if item.x == 0 and item.y == 0:
            lat, lon, _ = v.ned_to_geodetic(v.position_ned)
            return v.geodetic_to_ned(lat, lon, alt)
        return v.geodetic_to_ned(item.x / 1e7, item.y / 1e7, alt)

    def _advance(self, reached: int | None) -> None:
        v = self.v
        if reached is not None:
            v.fake.send("mission_item_reached", seq=reached)
        items = self.items()
        self.segment_start = v.position_ned
        self.arrived_s = None
        if v.state.current_seq + 1 < len(items):
            v.state.current_seq += 1
        else:
            self.started = False
            v.hold_at(v.position_ned)
            if v.autopilot == "px4":
                v.set_mode("AUTO.LOITER", "mission finished")
        v.fake.mission.send_current()

    def target(self, now: float) -> Target:
        """What the vehicle tracks at ``now`` in its mission mode (and the item logic: reached, next)."""
        v = self.v
        state, config = v.state, v.config
        items = self.items()
        first = 1 if state.home_at_seq0 else 0
        if not self.started or not items or state.current_seq >= len(items):
            return Target(v.holding_point())
        if state.current_seq < first:
            state.current_seq = first
        seq = state.current_seq
        item = items[seq]
        position, velocity = v.position_ned, v.velocity_ned
        cmd = int(item.command)
        if cmd == MavCmd.DO_CHANGE_SPEED:
            if item.param2 > 0:
                self.speed_m_s = float(item.param2)
            self._advance(None)
            return Target(position)
        if cmd == MavCmd.NAV_TAKEOFF:
            goal_alt = self._item_ned(item)[2]
            goal = (position[0], position[1], goal_alt) if self.segment_start is None \
                else (self.segment_start[0], self.segment_start[1], goal_alt)
            if abs(position[2] - goal_alt) < max(0.1, config.arrival_tolerance_m):
                self._advance(seq)
                return Target(goal)
            return v.goto(goal, self.segment_start or position, config.climb_speed_m_s)
        if cmd == MavCmd.NAV_RETURN_TO_LAUNCH:
            v.fake.send("mission_item_reached", seq=seq)
            v.set_mode(m.mode_for_role(v.autopilot, "rtl").name, "mission RTL item")
            return Target(position)
        if cmd == MavCmd.NAV_LAND:
            goal = self._item_ned(item)
            goal = (goal[0], goal[1], position[2])
            if math.hypot(goal[0] - position[0], goal[1] - position[1]) < max(0.3, config.arrival_tolerance_m):
                v.set_mode(m.mode_for_role(v.autopilot, "land").name, "mission LAND item")
                return Target(None, (0.0, 0.0, config.land_speed_m_s))
            return v.goto(goal, self.segment_start or position, self.speed_m_s)
        if cmd in (MavCmd.NAV_WAYPOINT, MavCmd.NAV_LOITER_UNLIM, MavCmd.NAV_LOITER_TIME):
            goal = self._item_ned(item)
            if self.arrived_s is None and norm(sub(goal, position)) <= acceptance_radius_m(v.autopilot, v.params,
                                                                                           item.param2):
                self.arrived_s = now
                if cmd == MavCmd.NAV_LOITER_UNLIM:
                    v.fake.send("mission_item_reached", seq=seq)
            if self.arrived_s is not None:
                hold_s = float(item.param1) if cmd != MavCmd.NAV_LOITER_UNLIM else math.inf
                if now - self.arrived_s >= hold_s:
                    self._advance(seq)
                    return Target(None, velocity)  # fly on: the next item steers from the next step
                return Target(goal)
            return v.goto(goal, self.segment_start or position, self.speed_m_s)
        self._advance(None)  # a command the simulation does not model: skip it
        return Target(position)
