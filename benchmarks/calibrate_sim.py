"""Calibration of the simulated vehicle: the SITL experiments flown again on each profile, side by side.

The experiments (:mod:`uavgso.sim.calibration`) are the ones flown on the real SITL autopilots
(loopback, offboard, setpoints at 20 Hz, the vehicle's own reported position): hover at a fixed setpoint
3 m up for 15 s; a straight 20 m quintic line at 2 m/s peak, with position + velocity + acceleration
setpoints and with positions only; a blended corner at 1.5 m/s; the liftoff and a 1 m hover; and, for
ArduPilot, the Map 1 plan flown as rest-to-rest legs at 1.5 m/s and 1 m/s^2. Figures are means over seeds
(with the range).

* default: on the vehicle model itself (exact, deterministic, fast);
* ``--link``: hover and the two lines again over MAVLink on 127.0.0.1 against ``SimVehicle`` (the whole
  path: setpoint messages, the setpoint delay, LOCAL_POSITION_NED), in the vehicle's time;
* ``--flights N``: the demo's offboard flight of Map 1 (``uavgso/data/map1.yaml``: margin 0.1 m,
  corridor 0.6 m) with the project's ground station, N seeds per profile: how often it completes.

    python benchmarks/calibrate_sim.py                         # all profiles, 8 seeds
    python benchmarks/calibrate_sim.py --profiles px4-sih --seeds 16 --link --flights 8
    python benchmarks/calibrate_sim.py --markdown calibration.md
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")

import numpy as np  # noqa: E402

from uavgso.sim import calibration as cal  # noqa: E402
from uavgso.sim.config import PROFILES, SimConfig  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
FLIGHT_MAP1 = ROOT / "missions" / "flight" / "map1.yaml"
DEMO_MAP1 = ROOT / "uavgso" / "data" / "map1.yaml"
AUTOPILOT = {"ideal": "px4", "px4-sih": "px4", "ardupilot-sitl": "ardupilot"}

#: (figure key, label, unit) in table order; "_m" keys in metres, "_s" in seconds.
ROWS = [
    ("hover_max_m", "hover: wander max", "m"), ("hover_rms_m", "hover: wander RMS", "m"),
    ("hover_axis_max_n_m", "hover: max N", "m"), ("hover_axis_max_e_m", "hover: max E", "m"),
    ("hover_axis_max_d_m", "hover: max D", "m"), ("hover_true_h_max_m", "hover: truth, horizontal max", "m"),
    ("hover_height_vs_truth_max_m", "hover: height estimate vs truth, max", "m"),
    ("lag_ff_s", "line, pos+vel+acc: lag (best shift)", "s"),
    ("time_error_rms_ff_m", "line, pos+vel+acc: time error RMS", "m"),
    ("time_error_max_ff_m", "line, pos+vel+acc: time error max", "m"),
    ("line_rms_ff_m", "line, pos+vel+acc: distance from line RMS", "m"),
    ("line_max_ff_m", "line, pos+vel+acc: distance from line max", "m"),
    ("lag_pos_s", "line, positions only: lag (best shift)", "s"),
    ("line_rms_pos_m", "line, positions only: distance from line RMS", "m"),
    ("corner_max_m", "blended corner, 1.5 m/s: distance from path near the corner, max", "m"),
    ("liftoff_jump_m", "liftoff: height estimate jump", "m"),
    ("liftoff_settle_s", "liftoff: back within 0.2 m of the truth after", "s"),
    ("low_hover_max_m", "hover at 1 m: height error max (60 s)", "m"),
    ("map1_time_error_rms_m", "Map 1 legs: time error RMS", "m"),
    ("map1_time_error_max_m", "Map 1 legs: time error max", "m"),
    ("map1_path_rms_m", "Map 1 legs: distance from path RMS", "m"),
    ("map1_path_max_m", "Map 1 legs: distance from path max", "m"),
]


def map1_legs_ned() -> list[tuple[float, float, float]]:
    """The flight plan of Map 1 (missions/flight/map1.yaml), its waypoints ENU -> NED."""
    from uavgso.pipeline import run_pipeline
    from uavgso.mission_file import load_mission

    return [(float(y), float(x), float(-z)) for x, y, z in run_pipeline(load_mission(FLIGHT_MAP1)).waypoints]


def sitl_text(key: str) -> str:
    for figures in cal.SITL_FIGURES.values():
        if key in figures and figures[key] is not None:
            lo, hi = figures[key]  # type: ignore[misc]
            return f"{lo:g}" if lo == hi else f"{lo:g}-{hi:g}"
    return "-"


def cell(stats: dict[str, tuple[float, float, float]], key: str) -> str:
    if key not in stats:
        return "-"
    mean, lo, hi = stats[key]
    return f"{mean:.2f} ({lo:.2f}-{hi:.2f})"


def table(results: dict[str, dict[str, tuple[float, float, float]]], title: str) -> str:
    names = list(results)
    lines = [f"### {title}", "", "| figure | SITL | " + " | ".join(names) + " |",
             "|---|---|" + "---|" * len(names)]
    for key, label, unit in ROWS:
        if not any(key in results[n] for n in names):
            continue
        cells = " | ".join(cell(results[n], key) for n in names)
        lines.append(f"| {label} ({unit}) | {sitl_text(key)} | {cells} |")
    return "\n".join(lines)


# ------------------------------------------------------------------------------------------- over MAVLink

def link_flight(profile: str, reference: cal.Reference, duration_s: float, *, feed_forward: bool, seed: int,
                speedup: float, warmup_s: float = cal.WARMUP_S) -> cal.Flown:
    """The experiment over MAVLink: take off (PX4: offboard setpoints; ArduPilot: GUIDED takeoff), hover
    ``warmup_s``, stream ``reference``; positions from LOCAL_POSITION_NED, times from its time_boot_ms."""
    from uavgso.link.connection import Connection
    from uavgso.sim.vehicle import make_sim_autopilot
    from uavgso.autopilot import modes

    autopilot = AUTOPILOT[profile]
    fake, sim = make_sim_autopilot(autopilot, SimConfig.profile(profile, speedup=speedup, seed=seed))
    start = reference(np.zeros(1))[0][0]
    position_only = 0b0000_1001_1111_1000  # velocity, acceleration and yaw rate ignored
    mask = 0b0000_1000_0000_0000 if feed_forward else position_only  # with feed-forward: only yaw rate ignored

    def send(pos: Sequence[float], vel: Sequence[float] = (0.0, 0.0, 0.0), acc: Sequence[float] = (0.0, 0.0, 0.0),
             m: int = mask) -> None:
        conn.send("set_position_target_local_ned", time_boot_ms=0, target_system=1, target_component=1,
                  coordinate_frame=1, type_mask=m, x=pos[0], y=pos[1], z=pos[2], vx=vel[0], vy=vel[1], vz=vel[2],
                  afx=acc[0], afy=acc[1], afz=acc[2], yaw=0.0, yaw_rate=0.0)

    def command(cmd: int, *params: float) -> None:
        values = list(params) + [0.0] * (7 - len(params))
        conn.send("command_long", target_system=1, target_component=1, command=cmd, confirmation=0,
                  **{f"param{i + 1}": float(v) for i, v in enumerate(values)})

    def stream_until(vehicle_s: float, target=None) -> None:  # noqa: ANN001
        period_wall = 1.0 / (cal.RATE_HZ * speedup)
        while sim.now_s() < vehicle_s:
            if target is None:
                send(start, m=position_only)
            else:
                target(sim.now_s())
            time.sleep(period_wall)

    t, est, true = [], [], []
    with fake, Connection(fake.gcs_address, heartbeat_timeout_s=5.0) as conn, \
            conn.subscribe("LOCAL_POSITION_NED") as positions:
        if autopilot == "px4":
            command(400, 1)
            stream_until(sim.now_s() + 1.5)
            command(176, *modes.flight_mode("px4", "OFFBOARD").set_mode_params(True))
        else:
            command(176, *modes.flight_mode("ardupilot", "GUIDED").set_mode_params(False))
            time.sleep(0.2)
            command(400, 1)
            time.sleep(0.2)
            command(22, 0, 0, 0, 0, 0, 0, -float(start[2]))
        while sim.landed:
            stream_until(sim.now_s() + 0.2)
        t_measure = sim.now_s() + warmup_s
        stream_until(t_measure)
        p, v, a = reference(np.arange(0.0, duration_s + 1.0, 1.0 / cal.RATE_HZ))

        def along(now: float) -> None:
            k = min(int((now - t_measure) * cal.RATE_HZ), len(p) - 1)
            send(p[k], v[k], a[k])

        while positions.get(0.0) is not None:
            pass
        stream_until(t_measure + duration_s, along)
        left = [m for m in sim.modes
                if m.vehicle_s >= t_measure - warmup_s and not modes.is_offboard(autopilot, m.mode)]
        if left or not modes.is_offboard(autopilot, sim.mode):
            raise StalledRun(f"the vehicle left offboard ({left[0].reason if left else sim.mode}): the stream stalled")
        while True:
            msg = positions.get(0.0)
            if msg is None:
                break
            t.append(msg.time_boot_ms / 1000.0 - t_measure)
            est.append((msg.x, msg.y, msg.z))
            true.append((np.nan, np.nan, np.nan))
    t_rel = np.array(t)
    keep = t_rel >= 0
    t_rel = t_rel[keep]
    return cal.Flown(t_rel, np.array(est)[keep], np.array(true)[keep], reference(t_rel)[0])


class StalledRun(RuntimeError):
    """The setpoint stream stalled (a busy machine) and the vehicle's failsafe took over: fly it again."""


def retried(profile: str, reference: cal.Reference, duration_s: float, **options: object) -> cal.Flown:
    for attempt in range(3):
        try:
            return link_flight(profile, reference, duration_s, **options)  # type: ignore[arg-type]
        except StalledRun as exc:
            print(f"{profile}: {exc}; again", file=sys.stderr)
    raise SystemExit(f"{profile}: the setpoint stream stalled three times: the machine is too busy")


def link_experiments(profile: str, seed: int, speedup: float) -> dict[str, float]:
    start = (0.0, 0.0, -cal.HOVER_ALT_M)
    hover = retried(profile, cal.hold(start), cal.HOVER_S, feed_forward=True, seed=seed, speedup=speedup)
    figures = {k: v for k, v in cal.hover_figures(hover).items() if "true" not in k and "truth" not in k}
    ref, duration = cal.quintic_line(start, (cal.LINE_M, 0.0, -cal.HOVER_ALT_M), cal.LINE_PEAK_M_S)
    for ff, suffix in ((True, "ff"), (False, "pos")):
        flown = retried(profile, ref, duration + cal.MAX_LAG_S + 0.5, feed_forward=ff, seed=seed, speedup=speedup)
        figures.update(cal.line_figures(flown, ref, duration, suffix))
    return figures


# ------------------------------------------------------------------------------------------- Map 1 flights

def demo_flight(profile: str, seed: int, speedup: float) -> tuple[int, str, float]:
    """The demo's offboard flight of Map 1 (pymavlink, acceleration feed-forward as ``uavgso fly`` sends it):
    (exit code, one line, the largest deviation from the planned path)."""
    from uavgso.errors import FlightError
    from uavgso.link.connection import Connection
    from uavgso.sim.fake_autopilot import FakeAutopilot
    from uavgso.sim.vehicle import SimVehicle, spawn_below_start
    from uavgso.mission.items import GeoPoint
    from uavgso.offboard.flight import FlightOptions, OffboardFlight, stream_options
    from uavgso.offboard.pymavlink_backend import PymavlinkBackend
    from uavgso.offboard.streamer import OffboardAborted
    from uavgso.pipeline import run_pipeline
    from uavgso.mission_file import load_mission

    spec = load_mission(DEMO_MAP1)
    planned = run_pipeline(spec)
    home = GeoPoint(spec.home.lat_deg, spec.home.lon_deg, spec.home.alt_amsl_m)
    fake = FakeAutopilot(AUTOPILOT[profile], home=home)
    SimVehicle(fake, SimConfig.profile(profile, speedup=speedup, spawn=spawn_below_start(spec), seed=seed))
    with fake:
        backend = PymavlinkBackend(Connection(fake.gcs_address, heartbeat_timeout_s=5.0), acceleration=True)
        backend.open()
        try:
            stream = stream_options(20.0, speedup, acceptance_radius_m=spec.vehicle.acceptance_radius_m)
            options = FlightOptions(stream=stream, arm=True)
            flight = OffboardFlight(backend, spec, planned.problem.world, planned.trajectory, options,
                                    on_stage=lambda _t: None)
            try:
                report = flight.run()
                code, text = 0, "completed"
            except OffboardAborted as exc:
                report = flight.report(exc.log) if flight.corridor is not None else None
                code, text = exc.exit_code, str(exc).split(";")[0]
            except FlightError as exc:
                report, code, text = None, exc.exit_code, str(exc).split(";")[0]
        finally:
            backend.close()
    deviation = float(flight.corridor.deviation(report.flown_enu).max()) \
        if report is not None and flight.corridor is not None and len(report.flown_enu) else float("nan")
    return code, text, deviation


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--profiles", default=",".join(PROFILES), help="comma-separated (default: all)")
    parser.add_argument("--seeds", type=int, default=8, help="seeds 0..N-1 per profile (default 8)")
    parser.add_argument("--link", action="store_true", help="also fly hover and lines over MAVLink (SimVehicle)")
    parser.add_argument("--link-seeds", type=int, default=2, help="seeds of the MAVLink runs (default 2)")
    parser.add_argument("--speedup", type=float, default=5.0, help="clock speed-up of the MAVLink runs (default 5)")
    parser.add_argument("--flights", type=int, default=0, metavar="N",
                        help="also fly the demo's Map 1 offboard N times per profile (seeds 0..N-1)")
    parser.add_argument("--markdown", metavar="FILE", help="write the tables to FILE too")
    args = parser.parse_args()
    profiles = [p for p in args.profiles.split(",") if p]
    started = time.monotonic()
    legs = map1_legs_ned()
    model = {p: cal.summary(SimConfig.profile(p), range(args.seeds), corner=True, map1_legs_ned=legs) for p in profiles}
    out = [table(model, f"On the vehicle model: mean (min-max) over seeds 0-{args.seeds - 1}")]
    print(out[-1], "\n", flush=True)
    if args.link:
        link = {}
        for p in profiles:
            runs = [link_experiments(p, s, args.speedup) for s in range(args.link_seeds)]
            link[p] = {k: (float(np.mean([r[k] for r in runs])), min(r[k] for r in runs), max(r[k] for r in runs))
                       for k in runs[0]}
        out.append(table(link, f"Over MAVLink (SimVehicle, {args.speedup:g}x): mean (min-max) over seeds "
                               f"0-{args.link_seeds - 1}"))
        print(out[-1], "\n", flush=True)
    if args.flights:
        lines = ["### The demo's offboard flight of Map 1 (corridor 0.6 m, margin 0.1 m)", "",
                 "| profile | completed | largest deviation from the path (m), per seed | endings |",
                 "|---|---|---|---|"]
        for p in profiles:
            runs = [demo_flight(p, s, args.speedup) for s in range(args.flights)]
            done = sum(1 for code, _, _ in runs if code == 0)
            devs = ", ".join(f"{d:.2f}" for _, _, d in runs)
            kinds: dict[str, list[str]] = {}
            for code, text, _ in runs:
                kinds.setdefault("completed" if code == 0 else f"exit {code}: {text.split(':')[0]}", []).append(text)
            endings = "; ".join(f"{kind} ({len(texts)})" for kind, texts in sorted(kinds.items()))
            lines.append(f"| {p} | {done}/{len(runs)} | {devs} | {endings} |")
            print(lines[-1], flush=True)
        out.append("\n".join(lines))
    if args.markdown:
        Path(args.markdown).write_text("\n\n".join(out) + "\n", encoding="utf-8")
    print(f"({time.monotonic() - started:.0f} s)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
