"""Real PX4 and ArduPilot SITL for the ``sitl`` tests: find, unpack, start fresh, stop by PID.

Where the autopilots come from: ``UAVGSO_PX4_SITL`` / ``UAVGSO_ARDUPILOT_SITL`` (a folder with the
bundles' start.sh/stop.sh, e.g. around your own build), else the bundles in ``UAVGSO_SITL_BUNDLES``
(default ``../shared/sitl`` beside the clone), unpacked with ``tar -xJf`` once per session into a pytest
tmp folder. Without either, every sitl test module skips, with one line of reason for all of them. Each
test module gets its own fresh autopilot (new WORKDIR; ArduPilot's EEPROM wiped), started and stopped
through ``sitl/sitl.sh``, which waits for the lock ``/tmp/uavgso-sitl-KIND.lock`` and leaves it held by
the autopilot while it runs; teardown stops it by its PID, also when a test failed.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

from uavgso.mission.items import GeoPoint, MissionPlan
from uavgso.mission.source import load_mission_plan

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "sitl" / "sitl.sh"
BUNDLES = {"px4": "px4-sitl-sih-x86_64.tar.xz", "ardupilot": "ardupilot-copter-sitl-x86_64.tar.xz"}
FOLDERS = {"px4": "px4-sitl", "ardupilot": "ardupilot-sitl"}
OWN_BUILD = {"px4": "UAVGSO_PX4_SITL", "ardupilot": "UAVGSO_ARDUPILOT_SITL"}
PID_FILES = {"px4": "px4.pid", "ardupilot": "arducopter.pid"}
#: Where the tests put the vehicle: 2 m west of the missions' home (PX4 SIH's default home), so that it
#: takes off clear of every map's obstacles inflated by the planning margin (Map 2's first wall starts
#: 0.1 m east of the missions' home; PX4 SIH's estimate of where it stands drifts by up to 0.5 m between
#: flights) and within a short lead-in of every start.
HOME = GeoPoint(47.397742, 8.5455675, 488.0)
LOCK_WAIT_S = 1800.0  # for another user's autopilot of the same kind to finish (sitl.sh waits as long)
START_TIMEOUT_S = 120.0  # from holding the lock to the autopilot being up


@dataclass(frozen=True, slots=True)
class Sitl:
    """A running SITL autopilot: ``connection`` is its GCS link, ``second`` the other one (PX4's API link
    on 14540; ArduPilot's SERIAL1 on 5762, which streams nothing unless asked)."""

    kind: str
    connection: str
    second: str
    home: GeoPoint
    workdir: Path
    pid: int
    speedup: float = 1.0  # ArduPilot's SPEEDUP: its clock runs this much faster than wall time


def bundles_dir() -> Path:
    """Where the SITL bundles are: UAVGSO_SITL_BUNDLES, default the shared folder beside the clone."""
    return Path(os.environ.get("UAVGSO_SITL_BUNDLES", ROOT.parent / "shared" / "sitl"))


def _own_build(kind: str) -> Path | None:
    value = os.environ.get(OWN_BUILD[kind])
    return Path(value) if value else None


def _available(kind: str) -> bool:
    return _own_build(kind) is not None or (bundles_dir() / BUNDLES[kind]).is_file()


def _skip_unless_available(kind: str) -> None:
    if not _available(kind):
        pytest.skip(f"no {kind} SITL: no {BUNDLES[kind]} in {bundles_dir()} and {OWN_BUILD[kind]} is not set")


def skip_module_without_autopilots() -> None:
    """Skip the calling test module when no SITL autopilot is there at all (raised here, so that pytest
    folds the skips of all modules into one line)."""
    if not any(_available(kind) for kind in BUNDLES):
        pytest.skip(f"no SITL autopilots: no bundles in {bundles_dir()} (UAVGSO_SITL_BUNDLES) and neither "
                    "UAVGSO_PX4_SITL nor UAVGSO_ARDUPILOT_SITL is set (see sitl/README.md)", allow_module_level=True)


@pytest.fixture(scope="session")
def sitl_folder(tmp_path_factory: pytest.TempPathFactory) -> Callable[[str], Path]:
    """kind -> the folder with start.sh/stop.sh: the user's own, or the bundle unpacked on first use."""
    folders: dict[str, Path] = {}

    def folder(kind: str) -> Path:
        if kind not in folders:
            own = _own_build(kind)
            if own is None:
                target = tmp_path_factory.mktemp(f"{kind}-bundle")
                subprocess.run(["tar", "-xJf", str(bundles_dir() / BUNDLES[kind]), "-C", str(target)], check=True)
                own = target / FOLDERS[kind]
            folders[kind] = own
        return folders[kind]

    return folder


def _env(kind: str, folder: Path, speedup: float = 1.0) -> dict[str, str]:
    env = dict(os.environ, **{OWN_BUILD[kind]: str(folder)}, UAVGSO_SITL_LOCK_WAIT_S=str(int(LOCK_WAIT_S)),
               SPEEDUP=f"{speedup:g}")
    if kind == "px4":
        env.update(PX4_HOME_LAT=str(HOME.lat_deg), PX4_HOME_LON=str(HOME.lon_deg), PX4_HOME_ALT=str(HOME.alt_m))
    else:
        env["HOME_LOC"] = f"{HOME.lat_deg},{HOME.lon_deg},{HOME.alt_m},0"
    return env


def _tcp_open(port: int) -> bool:
    try:
        socket.create_connection(("127.0.0.1", port), timeout=0.2).close()
        return True
    except OSError:
        return False


def _log_tail(workdir: Path) -> str:
    logs = sorted(workdir.glob("*.log"))
    return logs[0].read_text(errors="replace")[-800:] if logs else "(no log)"


def _wait(kind: str, proc: subprocess.Popen[str], ready: Callable[[int | None], bool], timeout_s: float,
          what: str, workdir: Path) -> None:
    deadline = time.monotonic() + timeout_s
    while not ready(rc := proc.poll()):
        if rc not in (None, 0):
            raise RuntimeError(f"{kind} SITL did not start (exit {rc}): {proc.stdout.read().strip()}")
        if time.monotonic() > deadline:
            raise RuntimeError(f"{kind} SITL: {what} within {timeout_s:g} s; log tail: {_log_tail(workdir)}")
        time.sleep(0.1)


def _wait_until_up(kind: str, proc: subprocess.Popen[str], workdir: Path) -> int:
    """The autopilot's PID once it is up: PX4 when start.sh is done ("Ready for takeoff"), ArduPilot as
    soon as its PID is written and TCP 5760 accepts (not 3 s later), so the first upload meets its boot."""
    locked = workdir / "uavgso-sitl-dir"  # sitl.sh writes it once it holds the lock
    pid_file = workdir / PID_FILES[kind]
    _wait(kind, proc, lambda rc: rc == 0 or locked.is_file(), LOCK_WAIT_S, f"no lock on /tmp/uavgso-sitl-{kind}.lock",
          workdir)
    _wait(kind, proc, lambda rc: pid_file.is_file() and (rc == 0 or (kind == "ardupilot" and _tcp_open(5760))),
          START_TIMEOUT_S, "not up", workdir)
    return int(pid_file.read_text().split()[0])


def _stop(kind: str, folder: Path, workdir: Path, proc: subprocess.Popen[str]) -> None:
    """Stop by PID (sitl.sh stop -> the bundle's stop.sh), then make sure the process we started is gone."""
    try:
        proc.wait(timeout=30)
    except subprocess.TimeoutExpired:
        proc.kill()
    pid_file = workdir / PID_FILES[kind]
    pid = int(pid_file.read_text().split()[0]) if pid_file.is_file() else None
    subprocess.run([str(SCRIPT), kind, "stop", str(workdir)], env=_env(kind, folder), capture_output=True,
                   timeout=60, check=False)
    if pid is not None:
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass


def _autopilot(kind: str, folder: Path, workdir: Path, speedup: float = 1.0) -> Iterator[Sitl]:
    args = [str(SCRIPT), kind, "start", *(["-w"] if kind == "ardupilot" else []), str(workdir)]
    proc = subprocess.Popen(args, env=_env(kind, folder, speedup), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True)
    try:
        pid = _wait_until_up(kind, proc, workdir)
        if kind == "px4":
            yield Sitl(kind, "udpin:127.0.0.1:14550", "udpin:127.0.0.1:14540", HOME, workdir, pid)
        else:
            yield Sitl(kind, "tcp:127.0.0.1:5760", "tcp:127.0.0.1:5762", HOME, workdir, pid, speedup)
    finally:
        _stop(kind, folder, workdir, proc)


@pytest.fixture(scope="module")
def px4_sitl(sitl_folder: Callable[[str], Path], tmp_path_factory: pytest.TempPathFactory) -> Iterator[Sitl]:
    """A factory-fresh PX4 SIH for this module (GCS link: udpin:127.0.0.1:14550)."""
    _skip_unless_available("px4")
    yield from _autopilot("px4", sitl_folder("px4"), tmp_path_factory.mktemp("px4-work"))


@pytest.fixture(scope="module")
def ardupilot_sitl(sitl_folder: Callable[[str], Path], tmp_path_factory: pytest.TempPathFactory) -> Iterator[Sitl]:
    """A fresh ArduCopter (EEPROM wiped) for this module (tcp:127.0.0.1:5760), yielded as soon as it listens."""
    _skip_unless_available("ardupilot")
    yield from _autopilot("ardupilot", sitl_folder("ardupilot"), tmp_path_factory.mktemp("ardupilot-work"))


@pytest.fixture(scope="module")
def ardupilot_sitl_4x(sitl_folder: Callable[[str], Path], tmp_path_factory: pytest.TempPathFactory) -> Iterator[Sitl]:
    """As ``ardupilot_sitl``, its clock 4 times faster than wall time (AUTO missions flew the same tracks
    at 4x as at 1x: docs/auto-flight.md)."""
    _skip_unless_available("ardupilot")
    yield from _autopilot("ardupilot", sitl_folder("ardupilot"), tmp_path_factory.mktemp("ardupilot-work"), 4.0)


@pytest.fixture(scope="session")
def map1_plan() -> Callable[[str], MissionPlan]:
    """autopilot -> missions/map1.yaml planned and compiled, as ``uavgso upload missions/map1.yaml`` does
    (planned once per session; this also warms numba's cache for the CLI runs)."""
    plans: dict[str, MissionPlan] = {}

    def plan(autopilot: str) -> MissionPlan:
        if autopilot not in plans:
            plans[autopilot] = load_mission_plan(ROOT / "missions" / "map1.yaml", autopilot=autopilot)
        return plans[autopilot]

    return plan


@pytest.fixture(scope="session")
def uavgso_cli() -> Callable[..., subprocess.CompletedProcess[str]]:
    """Run ``python3 -m uavgso ARGS`` in the repository root, with this checkout's package first on the path."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")])))

    def run(*args: str, timeout_s: float = 180.0) -> subprocess.CompletedProcess[str]:
        return subprocess.run([sys.executable, "-m", "uavgso", *args], cwd=ROOT, env=env, capture_output=True,
                              text=True, timeout=timeout_s, check=False)

    return run
