"""The offboard sequence and its safety rules, the same for every backend.

1. **Pre-stream**: send the first setpoint (where the vehicle is) at the stream rate for at least
   ``prestream_s`` vehicle seconds (PX4 >= 1.14 wants about 1 s of setpoints before OFFBOARD), then ask
   for OFFBOARD/GUIDED while the stream goes on, and wait until the vehicle's HEARTBEAT shows it.
2. **Stream** the phases (lead-in, trajectory) on a :class:`~uavgso.offboard.scheduler.RateScheduler`
   in the vehicle's time; a late scheduler jumps to the setpoint due now rather than falling behind.
3. **Settle** on the last setpoint until the vehicle is within the acceptance radius of it.
4. **Safe stop**: command hold (PX4 AUTO.LOITER, ArduPilot LOITER, or BRAKE when aborting) *while still
   streaming*, and stop the stream once the vehicle has accepted it, so the vehicle is never left in
   offboard without setpoints. After a corridor violation the vehicle is first braked in offboard (the
   last setpoint at rest, until it has slowed, at most ``brake_s``): the autopilots' holds brake gently.

A watchdog checks on every tick: nothing heard from the vehicle (heartbeat or position) for
``link_timeout_s`` wall seconds, the vehicle leaving offboard by itself (pilot, failsafe), or an
:meth:`OffboardStreamer.abort` (from another thread). Each ends in an :class:`OffboardAborted` (a
FlightError, exit 7) after the safe stop, except when the vehicle left offboard by itself: then the
stream just stops and the mode someone else chose is not overridden. Ctrl-C (KeyboardInterrupt) runs the safe stop too and
is raised again. When the backend sees the vehicle's timestamps, the pre-stream also checks that the
vehicle's clock runs at ``time_scale`` (a simulation's speed-up): a mismatch would fly the trajectory
at the wrong speed, so it is refused before the mode switch.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from ..autopilot import modes
from ..errors import FlightError, UsageError
from .backend import OffboardBackend, PendingCommand, PositionSample
from .correction import CorrectionOptions, TrackingCorrection
from .scheduler import RateScheduler, TickStats
from .setpoints import Setpoint, SetpointSeries

log = logging.getLogger(__name__)

_CLOCK_CHECK_MIN_WALL_S = 0.3  # the pre-stream lasts at least this long when the clock can be checked
_HOLD_RETRY_S = 0.5  # a hold not accepted within this (wall seconds) is asked for again
_CLOCK_TOLERANCE = 0.25  # relative mismatch between the vehicle's clock rate and time_scale that is refused


@dataclass(frozen=True, slots=True)
class StreamOptions:
    """Timing of the sequence. ``rate_hz``, ``prestream_s`` and ``settle_timeout_s`` are in vehicle
    seconds (the vehicle's clock runs ``time_scale`` times the wall clock); the link and command
    timeouts are wall seconds (they are about the link)."""

    rate_hz: float = 20.0
    time_scale: float = 1.0
    prestream_s: float = 1.2
    link_timeout_s: float = 1.5
    mode_timeout_s: float = 3.0
    hold_timeout_s: float = 3.0  # PX4 heartbeats come at 1 Hz: the new mode shows up to 1 s after the ACK
    #: On leaving the corridor the vehicle is first braked in offboard, to the last setpoint at rest, for up
    #: to this many vehicle seconds (until slower than _BRAKED_M_S), then held: the autopilot's own hold
    #: brakes on a gentle, jerk-limited profile (PX4 SIH: 1-1.4 m past the trip point). 0: hold at once.
    brake_s: float = 1.5
    settle_timeout_s: float = 10.0
    acceptance_radius_m: float = 0.5
    check_clock: bool = True
    correction: CorrectionOptions = CorrectionOptions()

    def __post_init__(self) -> None:
        for name in ("rate_hz", "time_scale", "link_timeout_s", "mode_timeout_s", "hold_timeout_s"):
            value = getattr(self, name)
            if not (value > 0 and math.isfinite(value)):
                raise UsageError(f"{name} must be positive, got {value}")
        if not (self.brake_s >= 0 and math.isfinite(self.brake_s)):
            raise UsageError(f"brake_s must be a finite number >= 0, got {self.brake_s}")
        if self.prestream_s < 1.0:
            raise UsageError(f"prestream_s must be at least 1 s (PX4 needs a running stream), got {self.prestream_s}")


@dataclass(frozen=True, slots=True)
class Progress:
    """Where the flight is, for a progress display."""

    phase: str
    elapsed_s: float  # vehicle seconds into the streamed phases
    total_s: float
    to_go_m: float  # path length left
    error_m: float | None  # distance from the vehicle to the current setpoint


@dataclass(slots=True)
class PhaseLog:
    name: str
    series: SetpointSeries
    started_wall_s: float = math.nan  # monotonic time of its first setpoint
    ended_wall_s: float = math.nan


@dataclass(slots=True)
class StreamLog:
    """Everything the streamer did and heard, for the report."""

    backend: str
    autopilot: str
    time_scale: float
    rate_hz: float
    phases: list[PhaseLog]
    positions: list[PositionSample] = field(default_factory=list)
    sent: int = 0
    stats: TickStats = field(default_factory=TickStats)
    prestream_started_wall_s: float = math.nan
    mode_requested_wall_s: float = math.nan
    offboard_confirmed_wall_s: float = math.nan
    stopped_wall_s: float = math.nan
    clock_ratio: float | None = None
    final_mode: str = ""
    hold_confirmed: bool = False
    reached_goal: bool = False
    goal_distance_m: float = math.nan
    outcome: str = "not started"
    violation: str | None = None  # the monitor's reason, when it stopped the flight


class OffboardAborted(FlightError):
    """The flight ended early (link lost, vehicle left offboard, abort); ``log`` has what was flown."""

    def __init__(self, message: str, log: StreamLog) -> None:
        super().__init__(message)
        self.log = log


class _Stop(Exception):
    """Internal: leave the stream loop for the safe stop (urgent = brake)."""

    def __init__(self, reason: str, urgent: bool = True, usage: bool = False, command_hold: bool = True,
                 brake: bool = False) -> None:
        super().__init__(reason)
        self.reason = reason
        self.urgent = urgent
        self.brake = brake  # brake in offboard before the hold (the vehicle left its corridor)
        self.usage = usage
        self.command_hold = command_hold  # False when the vehicle already left offboard: do not override that


ProgressFn = Callable[[Progress], None]
#: Safety check of one position: None when safe, else the reason to stop (one line).
MonitorFn = Callable[[PositionSample], str | None]
_FRESH_POSITION_S = 0.3  # older positions do not feed the tracking correction
_ALONG_MIN_SPEED_M_S = 0.2  # below this reference speed the whole error is corrected
_BRAKED_M_S = 0.3  # braking in offboard ends below this speed


class OffboardStreamer:
    """Runs the sequence of the module docstring on one backend."""

    def __init__(self, backend: OffboardBackend, options: StreamOptions = StreamOptions(), *,
                 on_progress: ProgressFn | None = None, monitor: MonitorFn | None = None) -> None:
        self.backend = backend
        self.options = options
        self.on_progress = on_progress
        self.monitor = monitor
        self.correction = TrackingCorrection(options.correction)
        self._abort_reason: str | None = None
        self._abort_lock = threading.Lock()
        self._last_sent: Setpoint | None = None
        #: The log of the flight under way or last flown (read it after an interrupt: did the hold take?).
        self.log: StreamLog | None = None

    def abort(self, reason: str) -> None:
        """Ask a running flight to stop safely (thread-safe); it then raises OffboardAborted(reason)."""
        with self._abort_lock:
            if self._abort_reason is None:
                self._abort_reason = reason

    # ------------------------------------------------------------------------------------ the flight
    def fly(self, phases: Sequence[tuple[str, SetpointSeries]]) -> StreamLog:
        """Pre-stream, switch, stream ``phases`` in order, settle, hold; returns the log (or raises)."""
        phases = [(name, s) for name, s in phases if len(s)]
        if not phases:
            raise UsageError("nothing to fly: no setpoints")
        opts = self.options
        flight = StreamLog(self.backend.name, self.backend.autopilot, opts.time_scale, opts.rate_hz,
                           [PhaseLog(name, series) for name, series in phases])
        self.log = flight
        scheduler = RateScheduler(opts.rate_hz, opts.time_scale)
        flight.stats = scheduler.stats
        try:
            self._prestream_and_switch(flight, scheduler)
            for phase in flight.phases:
                self._stream_phase(flight, scheduler, phase)
            self._settle(flight, scheduler)
        except _Stop as stop:
            if stop.command_hold:
                self._safe_stop(flight, scheduler, urgent=stop.urgent, brake=stop.brake)
            else:
                self._stop_stream(flight)
            flight.outcome = stop.reason
            if stop.usage:
                raise UsageError(stop.reason) from None
            ending = self._ended_in(flight) if stop.command_hold else (
                f"; the setpoint stream stopped and the vehicle stays in {flight.final_mode or 'its mode'}")
            raise OffboardAborted(stop.reason + ending, flight) from None
        except KeyboardInterrupt:
            self._safe_stop(flight, scheduler, urgent=True)
            flight.outcome = "interrupted"
            raise
        self._safe_stop(flight, scheduler, urgent=False)
        flight.outcome = "completed"
        return flight

    def _ended_in(self, flight: StreamLog) -> str:
        if flight.hold_confirmed and math.isnan(flight.mode_requested_wall_s):
            return f"; the vehicle was commanded to {flight.final_mode or 'hold'} before it was asked into offboard"
        if flight.hold_confirmed:
            return f"; the vehicle was commanded to {flight.final_mode or 'hold'} and the setpoint stream stopped"
        hold = modes.mode_for_role(self.backend.autopilot, "hold").name if self.backend.autopilot else "hold"
        return (f"; {hold} was commanded but not confirmed and the setpoint stream stopped, so the vehicle's "
                "own offboard-loss failsafe takes over")

    # ------------------------------------------------------------------------------------ steps
    def _send(self, flight: StreamLog, setpoint: Setpoint) -> None:
        self.backend.send_setpoint(setpoint)
        self._last_sent = setpoint
        flight.sent += 1

    def _watch(self, flight: StreamLog, *, in_offboard: bool, now: float | None = None) -> None:
        """The watchdog; raises _Stop. Also collects positions and checks each against the monitor."""
        fresh = self.backend.drain_positions()
        flight.positions.extend(fresh)
        if self.monitor is not None:
            for sample in fresh:
                if sample.wall_s < flight.prestream_started_wall_s:
                    continue  # heard before this flight began (e.g. on the ground before takeoff)
                reason = self.monitor(sample)
                if reason is not None:
                    flight.violation = reason
                    raise _Stop(reason, brake=True)
        status = self.backend.status()
        now = time.monotonic() if now is None else now
        with self._abort_lock:
            reason = self._abort_reason
        if reason is not None:
            raise _Stop(reason)
        silent = now - status.last_heard_s
        if silent > self.options.link_timeout_s:
            raise _Stop(f"link lost: nothing heard from the vehicle for {silent:.1f} s "
                        f"({self._where(flight)})")
        if in_offboard and status.mode and not modes.is_offboard(self.backend.autopilot, status.mode):
            # a pilot, a GCS or a failsafe took over: stop streaming and leave the vehicle in that mode
            raise _Stop(f"the vehicle left offboard by itself (now {status.mode}) ({self._where(flight)})",
                        urgent=False, command_hold=False)

    def _where(self, flight: StreamLog) -> str:
        for phase in flight.phases:
            if math.isnan(phase.started_wall_s):
                return "before the flight started"
            if math.isnan(phase.ended_wall_s):
                elapsed = (time.monotonic() - phase.started_wall_s) * self.options.time_scale
                return f"{elapsed:.1f} of {phase.series.duration_s:.1f} s into the {phase.name}"
        return "after the last setpoint"

    def _prestream_and_switch(self, flight: StreamLog, scheduler: RateScheduler) -> None:
        opts = self.options
        first = flight.phases[0].series.setpoint(0)
        hold = Setpoint(first.position_ned_m, (0.0, 0.0, 0.0), None, first.yaw_deg)
        scheduler.start()
        flight.prestream_started_wall_s = scheduler.started_at
        check_clock = opts.check_clock and self.backend.sees_vehicle_time
        min_wall = max(opts.prestream_s / opts.time_scale, _CLOCK_CHECK_MIN_WALL_S if check_clock else 0.0)
        request: PendingCommand | None = None
        deadline = math.inf
        while True:
            scheduler.wait()
            self._send(flight, hold)
            now = time.monotonic()
            self._watch(flight, in_offboard=False, now=now)
            if request is None:
                # >= prestream_s of vehicle time measured in whole periods already sent (sent - 1 intervals)
                streamed_s = (flight.sent - 1) / opts.rate_hz
                if streamed_s >= opts.prestream_s and now - scheduler.started_at >= min_wall:
                    if check_clock:
                        self._check_clock(flight)
                    request = self.backend.start_offboard()
                    flight.mode_requested_wall_s = now
                    deadline = now + opts.mode_timeout_s
                continue
            answer = request.poll()
            if answer is False:
                raise _Stop(f"the vehicle refused offboard control: {request.error}", urgent=False)
            status = self.backend.status()
            if answer and modes.is_offboard(self.backend.autopilot, status.mode):
                flight.offboard_confirmed_wall_s = now
                log.info("vehicle in %s after %.2f s of setpoints", status.mode,
                         (now - scheduler.started_at) * opts.time_scale)
                return
            if now > deadline:
                raise _Stop(f"the vehicle did not enter offboard within {opts.mode_timeout_s:g} s "
                            f"(command {'accepted' if answer else 'unanswered'}, mode {status.mode or 'unknown'})",
                            urgent=False)

    def _check_clock(self, flight: StreamLog) -> None:
        samples = [p for p in flight.positions if p.vehicle_s is not None]
        if len(samples) < 3 or samples[-1].wall_s - samples[0].wall_s < 0.2:
            log.debug("too few timed positions to check the vehicle's clock")
            return
        ratio = (samples[-1].vehicle_s - samples[0].vehicle_s) / (samples[-1].wall_s - samples[0].wall_s)
        flight.clock_ratio = ratio
        scale = self.options.time_scale
        if abs(ratio / scale - 1.0) > _CLOCK_TOLERANCE:
            raise _Stop(f"the vehicle's clock runs at {ratio:.2f}x wall time but the speed-up is {scale:g}: "
                        f"pass --speedup {round(ratio, 1):g} (1 for a real vehicle)", urgent=False, usage=True)

    def _stream_phase(self, flight: StreamLog, scheduler: RateScheduler, phase: PhaseLog) -> None:
        opts = self.options
        series = phase.series
        total = sum(p.series.duration_s for p in flight.phases)
        before = sum(p.series.duration_s for p in flight.phases[:flight.phases.index(phase)])
        remaining = series.remaining_length_m()
        later = sum(float(p.series.remaining_length_m()[0]) for p in flight.phases[flight.phases.index(phase) + 1:])
        first_tick = None
        while True:
            tick = scheduler.wait()
            now = time.monotonic()
            if first_tick is None:
                first_tick = tick
                phase.started_wall_s = scheduler.due_s(tick)
            # phase time from the schedule (not from the wall clock, whose jitter would repeat or skip
            # samples); after missed ticks the index has jumped, so this stays in step with the vehicle
            t = (tick - first_tick) / opts.rate_hz
            i = series.index_at(t)
            self._correct(phase, now)
            setpoint = self._corrected(series.setpoint(i))
            self._send(flight, setpoint)
            self._watch(flight, in_offboard=True, now=now)
            if self.on_progress is not None:
                self.on_progress(Progress(phase.name, before + min(t, series.duration_s), total,
                                          float(remaining[i]) + later, self._tracking_error(phase)))
            if t >= series.duration_s:
                phase.ended_wall_s = now
                return

    def _error_vector(self, phase: PhaseLog) -> np.ndarray | None:
        """Where the phase's setpoints were when the latest position was measured (its arrival) minus that
        position; comparing with the newest setpoint would add the telemetry's age to the error."""
        position = self.backend.status().position
        if position is None or position.wall_s < phase.started_wall_s:
            return None
        series = phase.series
        t = (position.wall_s - phase.started_wall_s) * self.options.time_scale
        ref = np.array([np.interp(t, series.t_s, series.position_ned_m[:, k]) for k in range(3)])
        return ref - np.asarray(position.position_ned_m)

    def _cross_track_error(self, phase: PhaseLog) -> np.ndarray | None:
        """The error vector without its component along the path: the vehicle's lag along the path is left
        alone (correcting it winds the offset up and overshoots every stop), its offset across is not."""
        error = self._error_vector(phase)
        position = self.backend.status().position
        if error is None or position is None:
            return error
        series = phase.series
        t = (position.wall_s - phase.started_wall_s) * self.options.time_scale
        vel = np.array([np.interp(t, series.t_s, series.velocity_ned_m_s[:, k]) for k in range(3)])
        speed = float(np.linalg.norm(vel))
        if speed < _ALONG_MIN_SPEED_M_S:
            return error
        along = vel / speed
        return error - float(error @ along) * along

    def _tracking_error(self, phase: PhaseLog) -> float | None:
        """Distance from the latest position to the setpoints' reference at its time, as the report measures it."""
        error = self._error_vector(phase)
        return None if error is None else float(np.linalg.norm(error))

    def _correct(self, phase: PhaseLog, now: float) -> None:
        """Feed the tracking correction with the latest position, if fresh (see :mod:`.correction`)."""
        position = self.backend.status().position
        fresh = position is not None and now - position.wall_s < _FRESH_POSITION_S
        self.correction.update(self._cross_track_error(phase) if fresh else None, now * self.options.time_scale)

    def _corrected(self, setpoint: Setpoint) -> Setpoint:
        offset = self.correction.offset
        if not offset.any():
            return setpoint
        p = np.asarray(setpoint.position_ned_m) + offset
        return dataclasses.replace(setpoint, position_ned_m=(float(p[0]), float(p[1]), float(p[2])))

    def _error(self, setpoint: Setpoint) -> float | None:
        position = self.backend.status().position
        if position is None:
            return None
        return math.dist(position.position_ned_m, setpoint.position_ned_m)

    def _settle(self, flight: StreamLog, scheduler: RateScheduler) -> None:
        opts = self.options
        last = flight.phases[-1].series
        final = last.setpoint(len(last) - 1)
        goal = Setpoint(final.position_ned_m, (0.0, 0.0, 0.0), None, final.yaw_deg)
        started = time.monotonic()
        while True:
            scheduler.wait()
            self._send(flight, self._corrected(goal))
            now = time.monotonic()
            self._watch(flight, in_offboard=True, now=now)
            error = self._error(goal)
            if error is not None:
                flight.goal_distance_m = error
                if error <= opts.acceptance_radius_m:
                    flight.reached_goal = True
                    return
            if (now - started) * opts.time_scale > opts.settle_timeout_s:
                raise _Stop(f"the vehicle did not reach the goal: still {flight.goal_distance_m:.2f} m away "
                            f"(acceptance radius {opts.acceptance_radius_m:g} m) after {opts.settle_timeout_s:g} s",
                            urgent=False)

    def _stop_stream(self, flight: StreamLog) -> None:
        """Stop streaming without commanding anything (never raises)."""
        try:
            self.backend.stop_setpoints()
        except Exception as exc:  # noqa: BLE001 - the stop must complete whatever the backend raises
            log.warning("could not stop the backend's setpoint stream: %s", exc)
        flight.positions.extend(self.backend.drain_positions())
        flight.stopped_wall_s = time.monotonic()
        flight.final_mode = self.backend.status().mode

    def _command_hold(self, urgent: bool) -> PendingCommand | None:
        try:
            return self.backend.hold(urgent=urgent)
        except Exception as exc:  # noqa: BLE001 - the stop sequence must go on whatever the backend raises
            log.warning("could not command hold: %s", exc)
            return None

    def _brake(self, flight: StreamLog, scheduler: RateScheduler, keep: Setpoint) -> None:
        """Stream ``keep`` (the last setpoint, at rest) until the vehicle is slower than _BRAKED_M_S, for at
        most ``brake_s``; stops early when the link goes quiet or the vehicle leaves offboard."""
        deadline = time.monotonic() + self.options.brake_s / self.options.time_scale
        while time.monotonic() < deadline:
            scheduler.wait()
            self._send(flight, keep)
            flight.positions.extend(self.backend.drain_positions())
            status = self.backend.status()
            if time.monotonic() - status.last_heard_s > self.options.link_timeout_s or \
                    (status.mode and not modes.is_offboard(self.backend.autopilot, status.mode)):
                return
            if status.position is not None and math.hypot(*status.position.velocity_ned_m_s) < _BRAKED_M_S:
                return

    def _safe_stop(self, flight: StreamLog, scheduler: RateScheduler, *, urgent: bool, brake: bool = False) -> None:
        """Hold first (still streaming the last setpoint), then stop the stream; never raises. With
        ``brake``, the vehicle is first braked in offboard (:meth:`_brake`)."""
        if math.isnan(flight.mode_requested_wall_s):
            # never asked into offboard (it still holds after its takeoff): stop, and make sure it holds
            self._stop_stream(flight)
            request = self._command_hold(urgent)
            deadline = time.monotonic() + self.options.hold_timeout_s
            while request is not None and time.monotonic() < deadline and not flight.hold_confirmed:
                mode = self.backend.status().mode
                flight.hold_confirmed = bool(request.poll()) or bool(mode and modes.is_holding(self.backend.autopilot,
                                                                                                mode))
                time.sleep(0.02)
            flight.final_mode = self.backend.status().mode
            return
        last = self._last_sent
        keep = Setpoint(last.position_ned_m, (0.0, 0.0, 0.0), None, last.yaw_deg) if last is not None else None
        in_offboard = not math.isnan(flight.offboard_confirmed_wall_s)
        if brake and in_offboard and keep is not None and self.options.brake_s > 0:
            try:
                self._brake(flight, scheduler, keep)
            except (Exception, KeyboardInterrupt) as exc:  # noqa: BLE001 - the hold must follow, even on Ctrl-C
                log.warning("braking in offboard stopped: %r", exc)
                urgent = True
        request = self._command_hold(urgent)
        retry_at = time.monotonic() + _HOLD_RETRY_S
        deadline = time.monotonic() + self.options.hold_timeout_s
        accepted = False
        try:
            # Keep streaming until the vehicle has accepted hold (or the time is up): stopping the stream
            # first would leave it in offboard without setpoints. Both autopilots answer DO_SET_MODE once
            # the mode has changed, so an accepted answer ends the stream at once; until the switch into
            # offboard was itself confirmed, that answer could be the switch's own, so then only the
            # heartbeat, showing the vehicle out of offboard, confirms it.
            while time.monotonic() < deadline:
                scheduler.wait()
                if keep is not None:
                    try:
                        self._send(flight, keep)
                    except Exception as exc:  # noqa: BLE001
                        log.warning("could not send the hold setpoint: %s", exc)
                        break
                mode = self.backend.status().mode
                if in_offboard and mode and modes.is_holding(self.backend.autopilot, mode):
                    accepted = True  # its heartbeat has gone from offboard to holding: the surest confirmation
                    break
                answer = request.poll() if request is not None else False
                if answer is False and time.monotonic() >= retry_at:
                    # refused or lost (PX4 right after the switch into offboard, whose DO_SET_MODE answer
                    # can be taken for this one's): ask again
                    log.warning("hold not accepted yet (%s); asking again", request.error if request else "not sent")
                    request = self._command_hold(urgent)
                    retry_at = time.monotonic() + _HOLD_RETRY_S
                accepted = accepted or bool(answer)
                if accepted and (in_offboard or (mode and not modes.is_offboard(self.backend.autopilot, mode))):
                    break
        finally:
            flight.hold_confirmed = accepted
            flight.positions.extend(self.backend.drain_positions())
            try:
                self.backend.stop_setpoints()
            except Exception as exc:  # noqa: BLE001
                log.warning("could not stop the backend's setpoint stream: %s", exc)
            flight.stopped_wall_s = time.monotonic()
            flight.final_mode = self.backend.status().mode
        if not flight.hold_confirmed:
            log.warning("hold was not confirmed by the vehicle; the setpoint stream stopped")
