"""STAND-IN, to be replaced at merge by the shared SITL fixtures (tests/sitl/conftest.py of the SITL branch).

Minimal ``px4_sitl`` / ``ardupilot_sitl`` fixtures for tests/sitl/test_auto_flight.py: one fresh autopilot
per test module from the prebuilt bundles (``UAVGSO_SITL_BUNDLES``, else ``../shared/sitl`` beside the
repository), unpacked once per session into a pytest temporary folder, started with the bundle's
``start.sh`` (new WORKDIR; ArduPilot with ``-w``, parameters wiped) and stopped by PID with its
``stop.sh``. Without the bundles every sitl test skips with one line. The yielded object carries only
what the tests use: ``kind``, ``gcs`` (uavgso's link), ``witness`` (the second link, for the track
recorder), ``home`` (lat, lon, alt AMSL), ``workdir``, ``pid``; the stand-in adds ``speedup`` (ArduPilot's
``SPEEDUP``, from ``UAVGSO_SITL_SPEEDUP``, default 1), which the tests read with a default of 1.
``UAVGSO_SITL_LOGDIR``: copy the autopilots' logs there when they stop.
"""

from __future__ import annotations

import os
import subprocess
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
BUNDLES = {"px4": ("px4-sitl-sih-x86_64.tar.xz", "px4-sitl", "px4.pid"),
           "ardupilot": ("ardupilot-copter-sitl-x86_64.tar.xz", "ardupilot-sitl", "arducopter.pid")}
HOME = (47.397742, 8.545594, 488.0)  # the paper maps' home, PX4 SIH's default


@dataclass(frozen=True, slots=True)
class Sitl:
    kind: str
    gcs: str
    witness: str
    home: tuple[float, float, float]
    workdir: Path
    pid: int
    speedup: float = 1.0


def _bundles() -> Path:
    return Path(os.environ.get("UAVGSO_SITL_BUNDLES", ROOT.parent / "shared" / "sitl"))


@pytest.fixture(scope="session")
def _unpacked(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    return {}


def _folder(kind: str, unpacked: dict[str, Path], tmp_path_factory: pytest.TempPathFactory) -> Path:
    archive, folder, _ = BUNDLES[kind]
    path = _bundles() / archive
    if not path.is_file():
        pytest.skip(f"no {kind} SITL bundle: {path} is missing (set UAVGSO_SITL_BUNDLES)")
    if kind not in unpacked:
        target = tmp_path_factory.mktemp(f"{kind}-bundle")
        subprocess.run(["tar", "-xJf", str(path), "-C", str(target)], check=True)
        unpacked[kind] = target / folder
    return unpacked[kind]


def _run(kind: str, unpacked: dict[str, Path], tmp_path_factory: pytest.TempPathFactory) -> Iterator[Sitl]:
    folder = _folder(kind, unpacked, tmp_path_factory)
    workdir = tmp_path_factory.mktemp(f"{kind}-work")
    env = dict(os.environ)
    speedup = 1.0
    if kind == "px4":
        env.update(PX4_HOME_LAT=str(HOME[0]), PX4_HOME_LON=str(HOME[1]), PX4_HOME_ALT=str(HOME[2]))
        cmd = [str(folder / "start.sh"), str(workdir)]
    else:
        speedup = float(os.environ.get("UAVGSO_SITL_SPEEDUP", "1"))
        env.update(HOME_LOC=f"{HOME[0]},{HOME[1]},{HOME[2]},0", SPEEDUP=f"{speedup:g}")
        cmd = [str(folder / "start.sh"), "-w", str(workdir)]
    subprocess.run(cmd, env=env, check=True, capture_output=True, timeout=150)
    pid = int((workdir / BUNDLES[kind][2]).read_text().split()[0])
    try:
        if kind == "px4":
            yield Sitl(kind, "udpin:127.0.0.1:14550", "udpin:127.0.0.1:14540", HOME, workdir, pid)
        else:
            yield Sitl(kind, "tcp:127.0.0.1:5760", "tcp:127.0.0.1:5762", HOME, workdir, pid, speedup)
    finally:
        subprocess.run([str(folder / "stop.sh"), str(workdir)], capture_output=True, timeout=60, check=False)
        keep = os.environ.get("UAVGSO_SITL_LOGDIR")  # the autopilot's own log, for a failed run
        if keep:
            for log in workdir.glob("*.log"):
                Path(keep).mkdir(parents=True, exist_ok=True)
                (Path(keep) / f"{kind}-{log.name}").write_bytes(log.read_bytes())


@pytest.fixture(scope="module")
def px4_sitl(_unpacked: dict[str, Path], tmp_path_factory: pytest.TempPathFactory) -> Iterator[Sitl]:
    """STAND-IN: a fresh PX4 SIH for this module."""
    yield from _run("px4", _unpacked, tmp_path_factory)


@pytest.fixture(scope="module")
def ardupilot_sitl(_unpacked: dict[str, Path], tmp_path_factory: pytest.TempPathFactory) -> Iterator[Sitl]:
    """STAND-IN: a fresh ArduCopter (EEPROM wiped) for this module."""
    yield from _run("ardupilot", _unpacked, tmp_path_factory)
