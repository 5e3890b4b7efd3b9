"""Flying an uploaded mission in AUTO (pymavlink backend): start it, follow it, wait for its end.

Start: PX4 switches to AUTO.MISSION and arms (PX4 takes off and flies on arming in Mission mode);
ArduPilot switches to GUIDED, arms (it refuses to arm in AUTO), switches to AUTO; both then get
MAV_CMD_MISSION_START, which ArduPilot needs to leave the ground in AUTO.

Progress comes from MISSION_CURRENT and MISSION_ITEM_REACHED, asked for as streams (ArduPilot sends
MISSION_CURRENT only when asked). Neither alone is reliable: both autopilots can skip the REACHED of an
item that completes in the same cycle as the next one (PX4 skips the goal waypoint before an RTL item).
So an item counts as passed once it was reached, or once a later item became current or was reached.
The flight is done when the goal (the last positional item before the mission's end) has passed and,
if the mission ends by returning or landing, once the vehicle has landed and disarmed.

Watching: every LOCAL_POSITION_NED received is handed to ``watch`` (with the phase: before or after the
goal); a reason it returns aborts the flight: the vehicle is commanded to hold (PX4 AUTO.LOITER,
ArduPilot BRAKE), the hold is confirmed from its HEARTBEAT, and :class:`MissionAborted` is raised (exit 7)
with the reason and the partial report. The link watchdog of the offboard streamer applies too, and so
does a vehicle leaving AUTO by itself (a pilot, a failsafe): then the flight ends without overriding it.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from ..autopilot import modes
from ..autopilot.mavlink import MAVLINK_MSG_ID_MISSION_CURRENT
from ..autopilot.profiles import profile_for
from ..errors import FlightError
from ..mission.items import MavCmd, MissionPlan
from .backend import PendingCommand, PositionSample
from .pymavlink_backend import PymavlinkBackend

log = logging.getLogger(__name__)

_NAV_COMMANDS = frozenset({MavCmd.NAV_TAKEOFF, MavCmd.NAV_WAYPOINT, MavCmd.NAV_LOITER_TIME, MavCmd.NAV_LOITER_UNLIM,
                           MavCmd.NAV_LAND})
_ENDS_ON_GROUND = frozenset({MavCmd.NAV_RETURN_TO_LAUNCH, MavCmd.NAV_LAND})
ARM_RETRY_S = 15.0  # wall seconds a temporarily rejected arming is retried
#: Modes a mission may pass through by its own items, besides the mission mode (PX4 runs RTL and LAND
#: items in their own modes and loiters once the list is done; ArduPilot runs them inside AUTO).
_MISSION_MODES = {"px4": frozenset({"AUTO.MISSION", "AUTO.RTL", "AUTO.LAND", "AUTO.LOITER"}),
                  "ardupilot": frozenset({"AUTO", "RTL", "LAND"})}

#: ``watch(samples, after_goal)``: the positions received since the last call; a one-line reason aborts.
WatchFn = Callable[[Sequence[PositionSample], bool], "str | None"]


@dataclass
class MissionFlightReport:
    """What the AUTO flight did: items passed (in order), timings, whether it landed, the flown track.

    ``*_wall_s`` are monotonic wall-clock seconds (comparable with other recordings in this machine's
    processes); ``vehicle_s`` is the flight's duration in vehicle seconds (wall x speed-up).
    """

    reached: list[int]
    expected: list[int]
    vehicle_s: float
    wall_s: float
    landed: bool
    final_mode: str
    positions: list[PositionSample] = field(repr=False, default_factory=list)
    goal_reached_wall_s: float = float("inf")
    started_wall_s: float = float("nan")
    ended_wall_s: float = float("nan")
    outcome: str = "completed"
    hold_confirmed: bool = False

    @property
    def track_ned(self) -> NDArray[np.float64]:
        """Every position received from the start of the mission to its end (landing included)."""
        return np.array([p.position_ned_m for p in self.positions], dtype=np.float64).reshape(-1, 3)

    @property
    def track_to_goal_ned(self) -> NDArray[np.float64]:
        """The positions up to the goal's MISSION_ITEM_REACHED (without the return home)."""
        return np.array([p.position_ned_m for p in self.positions if p.wall_s <= self.goal_reached_wall_s],
                        dtype=np.float64).reshape(-1, 3)


class MissionAborted(FlightError):
    """The mission flight was stopped (exit 7); ``report`` holds what was flown until then."""

    def __init__(self, message: str, report: MissionFlightReport) -> None:
        super().__init__(message)
        self.report = report


def positional_items(plan: MissionPlan) -> list[int]:
    """The seq numbers of the items that move the vehicle (takeoff, waypoints, loiters, land)."""
    first = 1 if profile_for(plan.autopilot).home_item_at_seq0 else 0
    return [item.seq for item in plan.mission[first:] if int(item.command) in _NAV_COMMANDS]


class _Progress:
    """Which items have passed, from MISSION_ITEM_REACHED and MISSION_CURRENT together."""

    def __init__(self, expected: list[int]) -> None:
        self.expected = expected
        self.reached: list[int] = []
        self.highest = -1  # highest seq reached or made current after one was reached
        self.current = -1

    def on_reached(self, seq: int) -> None:
        if seq not in self.reached:
            self.reached.append(seq)
        self.highest = max(self.highest, seq)

    def on_current(self, seq: int) -> None:
        # an item is behind us once a later one is current (the first current item is passed by nothing)
        self.current = seq
        self.highest = max(self.highest, seq - 1)

    def passed(self, seq: int) -> bool:
        return seq in self.reached or self.highest >= seq

    def passed_list(self) -> list[int]:
        return [seq for seq in self.expected if self.passed(seq)]


def fly_mission(backend: PymavlinkBackend, plan: MissionPlan, *, time_scale: float = 1.0, timeout_s: float = 600.0,
                stall_s: float = 120.0, link_timeout_s: float = 1.5, command_timeout_s: float = 5.0,
                hold_timeout_s: float = 3.0,
                on_progress: Callable[[int, int], None] | None = None, watch: WatchFn | None = None,
                on_armed: Callable[[], None] | None = None) -> MissionFlightReport:
    """Fly ``plan`` (already uploaded) in AUTO; ``timeout_s`` (the whole flight) and ``stall_s`` (no item
    passed for that long: the vehicle is held) are vehicle seconds. FlightError on failure, MissionAborted
    when ``watch`` stopped the flight (after a confirmed hold).

    ``on_armed`` runs once the vehicle is armed (before ArduPilot's mission start), e.g. to read its home,
    which both autopilots reset at arming.
    """
    expected = positional_items(plan)
    if not expected:
        raise FlightError("the mission has no positional items to fly")
    goal_seq = expected[-1]
    if int(plan.mission[goal_seq].command) == MavCmd.NAV_LAND:
        goal_seq = expected[-2] if len(expected) > 1 else goal_seq
    ends_on_ground = any(int(item.command) in _ENDS_ON_GROUND for item in plan.mission if item.seq > goal_seq)
    conn = backend.connection
    progress = _Progress(expected)
    positions: list[PositionSample] = []
    autopilot = backend.autopilot
    allowed = _MISSION_MODES.get(autopilot, frozenset())

    def wait(command: PendingCommand, what: str) -> None:
        if not command.wait(command_timeout_s):
            raise FlightError(f"could not {what}: {command.error}")

    def arm() -> None:
        """Arm; a TEMPORARILY_REJECTED (PX4 right after boot: "Resolve system health failures first") is
        retried for ``ARM_RETRY_S``, as MAVLink means it."""
        deadline = time.monotonic() + ARM_RETRY_S
        while True:
            command = backend.arm()
            if command.wait(command_timeout_s):
                return
            if "TEMPORARILY_REJECTED" not in (command.error or "") or time.monotonic() > deadline:
                raise FlightError(f"could not arm: {command.error}")
            time.sleep(1.0)

    def report(outcome: str, started: float, goal_wall: float, landed: bool, hold_confirmed: bool = False
               ) -> MissionFlightReport:
        now = time.monotonic()
        wall = now - started
        return MissionFlightReport(progress.passed_list(), expected, wall * time_scale, wall, landed,
                                   backend.status().mode, positions, goal_wall, started, now, outcome, hold_confirmed)

    conn.request_stream(MAVLINK_MSG_ID_MISSION_CURRENT, 2.0)
    with conn.subscribe("MISSION_ITEM_REACHED", "MISSION_CURRENT") as sub:
        backend.drain_positions()  # the flight's track starts here, on the ground
        status = backend.status()
        if autopilot == "px4":
            wait(backend.set_mode("mission"), "switch to AUTO.MISSION")
            if not status.armed:
                arm()
            if on_armed is not None:
                on_armed()
        else:
            if not status.armed:
                if status.mode != "GUIDED":
                    wait(backend.set_mode("offboard"), "switch to GUIDED for arming")
                arm()
            if on_armed is not None:
                on_armed()
            wait(backend.set_mode("mission"), "switch to AUTO")
        wait(backend.mission_start(), "start the mission")
        started = time.monotonic()
        deadline = started + timeout_s / time_scale
        landed = False
        seen_airborne = False
        in_mission = False
        goal_wall = float("inf")
        last_stream_ask = started
        shown = 0
        last_progress = started
        while True:
            msg = sub.get(0.02)
            while msg is not None:
                kind = msg.get_type()
                if kind == "MISSION_ITEM_REACHED":
                    progress.on_reached(int(msg.seq))
                    log.info("mission item %d reached", msg.seq)
                elif kind == "MISSION_CURRENT":
                    if int(msg.seq) != progress.current:
                        log.info("mission item %d current", msg.seq)
                    progress.on_current(int(msg.seq))
                msg = sub.get(0.0)
            if goal_wall == float("inf") and progress.passed(goal_seq):
                goal_wall = time.monotonic()
            done = len(progress.passed_list())
            if done != shown:
                shown, last_progress = done, time.monotonic()
                if on_progress is not None:
                    on_progress(done, len(expected))
            fresh = backend.drain_positions()
            positions.extend(fresh)
            status = backend.status()
            now = time.monotonic()
            if now - status.last_heard_s > link_timeout_s:
                raise FlightError(f"link lost during the mission: nothing heard for {now - status.last_heard_s:.1f} s "
                                  f"after {done}/{len(expected)} items; the vehicle continues on its own")
            if watch is not None and fresh:
                reason = watch(fresh, goal_wall != float("inf"))
                if reason is not None:
                    confirmed, mode = _hold(backend, hold_timeout_s)
                    positions.extend(backend.drain_positions())
                    ending = (f"; the vehicle was commanded to hold and is in {mode}" if confirmed else
                              f"; hold was commanded but not confirmed (the vehicle is in {mode or 'an unknown mode'})")
                    rep = report(reason, started, goal_wall, False, confirmed)
                    raise MissionAborted(reason + ending, rep)
            in_mission = in_mission or status.mode == modes.mode_for_role(autopilot, "mission").name
            if in_mission and status.armed and status.mode and status.mode not in allowed:
                raise MissionAborted(f"the vehicle left the mission by itself (now {status.mode}) after {done}/"
                                     f"{len(expected)} items; its mode is left as it is",
                                     report("left the mission", started, goal_wall, False))
            seen_airborne = seen_airborne or status.armed
            if progress.passed(goal_seq):
                if not ends_on_ground:
                    break
                if seen_airborne and not status.armed:
                    landed = True
                    break
            if now - last_stream_ask > 5.0:  # a lost request, or a vehicle that reset its streams
                conn.request_stream(MAVLINK_MSG_ID_MISSION_CURRENT, 2.0)
                last_stream_ask = now
            stalled = not progress.passed(goal_seq) and (now - last_progress) * time_scale > stall_s
            if now > deadline or stalled:
                why = (f"the mission made no progress for {stall_s:g} s" if stalled else
                       f"the mission did not finish within {timeout_s:g} s")
                confirmed, mode = _hold(backend, hold_timeout_s) if status.armed else (False, status.mode)
                ending = f"; the vehicle was commanded to hold and is in {mode}" if confirmed else ""
                raise MissionAborted(f"{why}: {done}/{len(expected)} items passed, mode {status.mode}{ending}",
                                     report(why, started, goal_wall, False, confirmed))
    rep = report("completed", started, goal_wall, landed)
    hold = modes.mode_for_role(autopilot, "hold").name
    log.debug("mission flown in %.1f s wall; the %s mode would hold", rep.wall_s, hold)
    return rep


def _hold(backend: PymavlinkBackend, timeout_s: float) -> tuple[bool, str]:
    """Command the fastest hold (PX4 AUTO.LOITER, ArduPilot BRAKE) and wait for the HEARTBEAT to show a
    holding mode; (confirmed, mode)."""
    deadline = time.monotonic() + timeout_s
    command = backend.hold(urgent=True)
    accepted = False
    while time.monotonic() < deadline:
        answer = command.poll()
        if answer is False:
            log.warning("hold refused: %s", command.error)
            break
        accepted = accepted or bool(answer)
        mode = backend.status().mode
        if accepted and modes.is_holding(backend.autopilot, mode):
            return True, mode
        time.sleep(0.01)
    return False, backend.status().mode


def describe(report: MissionFlightReport) -> str:
    """``4/4 positional items reached in 31.2 s, landed (disarmed)``."""
    got = sum(1 for seq in report.expected if seq in report.reached)
    end = ", landed and disarmed" if report.landed else f", now in {report.final_mode}"
    return f"{got}/{len(report.expected)} positional items reached in {report.vehicle_s:.1f} s{end}"
