"""Flights on a real SITL autopilot, watched by an independent witness (for the sitl tests and the benchmark).

:func:`fly` runs ``uavgso fly`` as a user would (a subprocess, ``--json``) while a
:class:`~uavgso.link.recorder.TrackRecorder` records GLOBAL_POSITION_INT on the autopilot's other link;
:func:`witness_check` measures that track against the planned path and the inflated obstacles;
:func:`return_home` brings the vehicle back to the ground at home for the next flight (RTL).
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from uavgso.geometry import World
from uavgso.link.connection import Connection
from uavgso.link.recorder import TRUTH, RecordedTrack, TrackRecorder
from uavgso.mission.items import GeoPoint
from uavgso.autopilot import modes
from uavgso.offboard.corridor import polyline_distance
from uavgso.offboard.pymavlink_backend import PymavlinkBackend
from uavgso.pipeline import run_pipeline
from uavgso.spec import MissionSpec
from uavgso.mission_file import load_mission

ROOT = Path(__file__).resolve().parents[2]
FLIGHT_MISSIONS = ROOT / "missions" / "flight"
#: Parameters that keep a test RTL short (return low and land at once); set before the first flight.
RTL_PARAMS = {"px4": {"RTL_RETURN_ALT": 7.0, "RTL_DESCEND_ALT": 7.0},
              "ardupilot": {"RTL_ALT_M": 7.0, "RTL_LOIT_TIME": 0.0}}


@dataclass
class Flight:
    """One ``uavgso fly`` run: exit code, its JSON report (None if it printed none), stderr, the witness track
    (the vehicle's GLOBAL_POSITION_INT) and the simulator's truth (None if the SITL sent none)."""

    code: int
    report: dict[str, Any] | None
    stderr: str
    track: RecordedTrack
    wall_s: float
    truth: RecordedTrack | None = None


def witness_on(connection: str, home) -> TrackRecorder:  # noqa: ANN001 - a spec.Home
    """A started recorder of the vehicle's estimate and the simulator's truth on ``connection``."""
    return TrackRecorder(Connection(connection, source_system=251, heartbeat_timeout_s=30.0), home,
                         sources=("GLOBAL_POSITION_INT", *TRUTH)).start()


def fly(connection: str, witness: str, mission: Path, *args: str, timeout_s: float = 300.0) -> Flight:
    """``uavgso fly MISSION --connection CONNECTION --arm --json ARGS`` with a witness on ``witness``."""
    spec = load_mission(mission)
    recorder = witness_on(witness, spec.home)
    started = time.monotonic()
    try:
        proc = subprocess.run([sys.executable, "-m", "uavgso", "fly", str(mission), "--connection", connection,
                               "--arm", "--json", *args], capture_output=True, text=True, timeout=timeout_s, cwd=ROOT)
    finally:
        track = recorder.stop()
    lines = [line for line in proc.stdout.splitlines() if line.startswith("{")]
    report = json.loads(lines[-1]) if lines else None
    ended = time.monotonic()
    truth = recorder.truth()
    return Flight(proc.returncode, report, proc.stderr, track.between(started, ended), ended - started,
                  truth.between(started, ended) if truth is not None else None)


@dataclass
class Signalled:
    """A ``uavgso fly`` stopped by a signal mid-trajectory: its exit, stderr, the witness track, the modes of
    the vehicle's heartbeats that arrived after uavgso had exited, and the simulator's truth (if sent)."""

    code: int
    stderr: str
    track: RecordedTrack
    modes_after: list[str]
    truth: RecordedTrack | None = None


def fly_and_signal(connection: str, witness: str, autopilot: str, mission: Path, sig: signal.Signals,
                   into_offboard_s: float = 3.0, watch_after_s: float = 3.0) -> Signalled:
    """``uavgso fly MISSION --arm``, sent ``sig`` ``into_offboard_s`` after the witness first saw the vehicle
    in offboard; then the vehicle's modes are watched for ``watch_after_s`` (a hold that did not take would
    show offboard, or the failsafe's mode)."""
    spec = load_mission(mission)
    recorder = witness_on(witness, spec.home)
    started = time.monotonic()
    proc = subprocess.Popen([sys.executable, "-m", "uavgso", "fly", str(mission), "--connection", connection,
                             "--arm"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, cwd=ROOT)

    def mode() -> str:
        beat = recorder.conn.vehicle_heartbeat
        return modes.mode_from_heartbeat(autopilot, int(beat.custom_mode)) if beat is not None else ""

    try:
        deadline = time.monotonic() + 180.0
        while not modes.is_offboard(autopilot, mode()) and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        assert modes.is_offboard(autopilot, mode()), f"never saw offboard (now {mode()!r}, exit {proc.poll()})"
        time.sleep(into_offboard_s)
        proc.send_signal(sig)
        _, stderr = proc.communicate(timeout=30)
        seen: list[str] = []  # from heartbeats that arrived after the exit (the last one before may be older)
        last = recorder.conn.vehicle_heartbeat
        until = time.monotonic() + watch_after_s
        while time.monotonic() < until:
            if recorder.conn.vehicle_heartbeat is not last:
                last = recorder.conn.vehicle_heartbeat
                seen.append(mode())
            time.sleep(0.02)
    finally:
        if proc.poll() is None:
            proc.kill()
        track = recorder.stop()
    truth, ended = recorder.truth(), time.monotonic()
    return Signalled(proc.returncode, stderr, track.between(started, ended), seen,
                     truth.between(started, ended) if truth is not None else None)


@dataclass(frozen=True)
class WitnessCheck:
    """The witness track against the plan: points inside obstacles inflated by the safety margin, and the
    distance from the planned path (from the start of the trajectory on, where the plan is the same
    whatever lead-in the vehicle needed)."""

    points: int
    inside: int
    max_deviation_m: float
    rms_deviation_m: float
    min_clearance_m: float
    collisions: int = 0  # points inside the raw obstacles


def planned_path(spec: MissionSpec) -> np.ndarray:
    """The planned trajectory densely sampled (the plan is deterministic: the same as ``fly`` flies)."""
    traj = run_pipeline(spec).trajectory
    return traj.evaluate(np.linspace(0.0, traj.duration_s, max(200, int(traj.duration_s * 50))))


def witness_check(spec: MissionSpec, track: RecordedTrack, path: np.ndarray) -> WitnessCheck:
    world = World.from_spec(spec, margin=spec.safety_margin_m)
    enu = track.enu
    inside = int(world.inside_inflated(enu).sum())
    collisions = int(World.from_spec(spec, margin=0.0).inside_inflated(enu).sum())
    near_start = np.flatnonzero(np.linalg.norm(enu - path[0], axis=1) < spec.corridor_m)
    near_goal = np.flatnonzero(np.linalg.norm(enu - path[-1], axis=1) < spec.vehicle.acceptance_radius_m)
    if not len(near_start) or not len(near_goal):
        return WitnessCheck(len(enu), inside, np.inf, np.inf, -np.inf, collisions)
    flown = enu[near_start[0]:near_goal[-1] + 1]
    deviation = polyline_distance(flown, path)
    return WitnessCheck(len(enu), inside, float(deviation.max()), float(np.sqrt(np.mean(deviation**2))),
                        float(world.clearance(enu).min()), collisions)


def set_params(connection: str, values: dict[str, float], timeout_s: float = 10.0) -> None:
    """PARAM_SET each value and wait for the vehicle to echo it."""
    with Connection(connection, source_system=252, heartbeat_timeout_s=30.0) as conn:
        with conn.subscribe("PARAM_VALUE") as sub:
            pending = dict(values)
            deadline = time.monotonic() + timeout_s
            next_send = 0.0
            while pending and time.monotonic() < deadline:
                if time.monotonic() >= next_send:
                    for name, value in pending.items():
                        conn.send("param_set", target_system=conn.target_system, target_component=conn.target_component,
                                  param_id=name.encode(), param_value=float(value), param_type=9)
                    next_send = time.monotonic() + 1.0
                msg = sub.get(0.2)
                if msg is not None:
                    name = msg.param_id.decode() if isinstance(msg.param_id, bytes) else str(msg.param_id)
                    name = name.rstrip("\x00")
                    if name in pending and abs(float(msg.param_value) - pending[name]) < 1e-3:
                        del pending[name]
            if pending:
                raise RuntimeError(f"the vehicle did not take the parameters {sorted(pending)}")


def return_home(connection: str, home: GeoPoint | None = None, timeout_s: float = 120.0) -> None:
    """RTL and wait until the vehicle has landed and disarmed (it then stands at home for the next flight).

    With ``home`` (the SITL's start point), home is set there first (MAV_CMD_DO_SET_HOME), so RTL lands the
    vehicle where the fixture started it: otherwise RTL returns to where the flight armed, and PX4 SIH's
    drifting estimate walked it 0.5 m towards Map 2's first wall within four flights.
    """
    backend = PymavlinkBackend(Connection(connection, source_system=253, heartbeat_timeout_s=30.0))
    backend.open()
    try:
        if not backend.status().armed:
            return
        if home is not None:
            now = backend.geo(3.0).home
            alt = now.alt_m if now is not None else home.alt_m
            if not backend.command("set home", 179, 0.0, 0.0, 0.0, 0.0, home.lat_deg, home.lon_deg, alt).wait(5.0):
                raise RuntimeError("the vehicle refused MAV_CMD_DO_SET_HOME")
        if not backend.set_mode("rtl").wait(10.0):
            raise RuntimeError("the vehicle refused RTL")
        deadline = time.monotonic() + timeout_s
        while backend.status().armed:
            if time.monotonic() > deadline:
                raise RuntimeError(f"the vehicle did not land and disarm within {timeout_s:g} s of RTL")
            time.sleep(0.2)
        time.sleep(1.0)  # PX4 restores its last mode after landing; let it settle before the next arm
    finally:
        backend.close()


def wait_until_armable(connection: str, timeout_s: float = 120.0) -> None:
    """Arm and disarm again once the vehicle allows it (ArduPilot refuses for ~40 s after a fresh start:
    "PreArm: Need Position Estimate")."""
    backend = PymavlinkBackend(Connection(connection, source_system=253, heartbeat_timeout_s=30.0))
    backend.open()
    try:
        deadline = time.monotonic() + timeout_s
        while True:
            prepare = backend.prepare_to_arm(backend.status().mode)
            if prepare is not None:
                prepare.wait(5.0)
            if backend.arm().wait(5.0):
                break
            if time.monotonic() > deadline:
                raise RuntimeError(f"the vehicle still refuses to arm after {timeout_s:g} s")
            time.sleep(3.0)
        backend.command("disarm", 400, 0.0).wait(5.0)
        while backend.status().armed and time.monotonic() < deadline:
            time.sleep(0.2)
    finally:
        backend.close()


def mavsdk_url(connection: str) -> str:
    """The MAVSDK URL of a pymavlink connection string (udpin:H:P -> udpin://H:P, tcp:H:P -> tcpout://H:P)."""
    kind, host, port = connection.split(":")
    return f"{'udpin' if kind == 'udpin' else 'tcpout'}://{host}:{port}"


def ready(sitl):  # noqa: ANN001, ANN201 - a conftest.Sitl
    """The autopilot made ready for flights: short RTLs between them, and armable."""
    set_params(sitl.connection, RTL_PARAMS[sitl.kind], timeout_s=60.0)
    wait_until_armable(sitl.connection)
    return sitl


def fly_and_check(sitl, mission: str, backend: str, *args: str):  # noqa: ANN001, ANN201
    """Fly ``missions/flight/MISSION.yaml`` with a witness, bring the vehicle home; (flight, spec, check)."""
    path = FLIGHT_MISSIONS / f"{mission}.yaml"
    connection = sitl.connection if backend == "pymavlink" else mavsdk_url(sitl.connection)
    try:
        flight = fly(connection, sitl.second, path, "--backend", backend, *args)
    finally:
        return_home(sitl.connection, sitl.home)
    spec = load_mission(path)
    return flight, spec, witness_check(spec, flight.track, planned_path(spec))


def one_line_error(stderr: str) -> str:
    errors = [line for line in stderr.splitlines() if line.startswith("uavgso: error:")]
    assert len(errors) == 1 and "Traceback" not in stderr, stderr[-2000:]
    return errors[0]


def assert_truth_clear(flight, spec, *, inflated: bool) -> None:  # noqa: ANN001
    """Where the simulator told the truth: the vehicle never was inside an obstacle (``inflated``: nor inside
    one inflated by the safety margin). Its estimate wanders from the truth, so this is the real check."""
    if flight.truth is None:
        return
    for margin in (0.0, spec.safety_margin_m) if inflated else (0.0,):
        inside = World.from_spec(spec, margin=margin).inside_inflated(flight.truth.enu)
        assert not inside.any(), (f"the simulator had the vehicle inside an obstacle inflated by {margin:g} m at "
                                  f"{np.round(flight.truth.enu[inside][0], 2).tolist()} ({inside.sum()} fixes)")


def assert_completed_in_corridor(flight, spec, witness) -> None:  # noqa: ANN001
    """Exit 0, a safe report, and a witness that saw the same (and the simulator's truth clear of the
    inflated obstacles)."""
    assert witness.inside == 0, witness
    assert_truth_clear(flight, spec, inflated=True)
    assert flight.code == 0, flight.stderr[-2000:]
    report = flight.report
    assert report["outcome"] == "completed" and report["reached_goal"] and report["safe"]
    assert report["track_points_in_obstacles"] == 0 and report["max_deviation_m"] <= spec.corridor_m
    assert report["hold_confirmed"]
    assert witness.points > 50, witness
    # the same track from another message at 10 Hz, its height from another datum (the witness's ground)
    assert witness.max_deviation_m <= spec.corridor_m + 0.25, witness


def assert_refused_for_its_accuracy(flight) -> None:  # noqa: ANN001
    """Exit 7 before arming: the vehicle states its position less precisely than the mission's margin."""
    assert flight.code == 7, flight.stderr[-2000:]
    error = one_line_error(flight.stderr)
    assert "states its position only to" in error and "safety margin" in error, error
    assert "armed" not in flight.stderr.replace("not armed", ""), flight.stderr[-2000:]


def assert_held_on_leaving_the_corridor(flight) -> None:  # noqa: ANN001
    """Exit 7, one line naming the corridor, after a hold the vehicle confirmed."""
    assert flight.code == 7, flight.stderr[-2000:]
    error = one_line_error(flight.stderr)
    assert "left the corridor" in error and "commanded to" in error and "not confirmed" not in error, error
