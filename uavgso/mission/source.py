"""One front door for "the mission to export or upload": a ready ``.plan``/``.waypoints`` file, or a
mission YAML that is planned (with the project's pipeline) and compiled here and now.

:func:`open_mission` does everything that can fail before a vehicle is involved (read and check the file,
plan the YAML) and :meth:`MissionSource.plan_for` then gives the plan for an autopilot; ``upload`` opens
the source before it connects, so a missing, malformed or impossible mission is exit 2 at once, not after
a heartbeat wait. Every plan handed out has passed :func:`uavgso.mission.validate.validate_plan`.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import UsageError
from ..files import read_text_file
from ..mission_file import load_mission
from .compiler import compile_plan
from .items import MissionPlan
from .planfile import plan_from_json
from .validate import validate_plan
from .wpl import wpl_to_plan

if TYPE_CHECKING:
    from ..pipeline import PipelineResult

MISSION_SUFFIXES = (".yaml", ".yml")


@dataclass(frozen=True)
class MissionSource:
    """A mission file, read (and a mission YAML planned) once. ``default`` is its plan for the autopilot
    asked for when it was opened, else for the one the file names (a .plan's firmwareType, a mission's
    ``mission.autopilot``; for .waypoints its layout: ArduPilot with a home line, else PX4)."""

    path: Path
    default: MissionPlan
    make: Callable[..., MissionPlan]  # make(autopilot=NAME): the plan for that autopilot

    def plan_for(self, autopilot: str | None = None) -> MissionPlan:
        """The validated plan for ``autopilot`` (None: ``default``)."""
        if autopilot is None or autopilot == self.default.autopilot:
            return self.default
        return self.make(autopilot=autopilot)


def _compiled(path: Path, result: "PipelineResult", *, autopilot: str | None, planner: str | None,
              seed: int | None) -> MissionPlan:
    spec = result.spec
    plan = compile_plan(result.waypoints, spec, autopilot=autopilot)
    provenance = {
        "source": str(path),
        "mission_name": spec.name,
        "planner": planner if planner is not None else spec.planner.algorithm,
        "seed": seed if seed is not None else spec.planner.seed,
    }
    return validate_plan(replace(plan, metadata={**plan.metadata, **provenance}), str(path))


def open_mission(path: str | Path, *, autopilot: str | None = None, planner: str | None = None,
                 seed: int | None = None, **overrides: object) -> MissionSource:
    """Read ``path`` and check it (and plan it when it is a mission YAML); ``autopilot`` is the one to
    expect (None: the file's own). Raises MissionFileError/UsageError (exit 2) or PlanningError (exit 6).

    * ``.plan``: read (``autopilot`` overrides its firmwareType).
    * ``.waypoints``: read; which line is home depends on the autopilot (by default the file's layout
      says which), see :mod:`uavgso.mission.wpl`.
    * ``.yaml``/``.yml``: loaded, planned with ``uavgso.pipeline.run_pipeline(spec, planner, seed)`` and
      compiled with :func:`compile_plan` (``autopilot`` overrides ``mission.autopilot``).

    ``planner``, ``seed`` and the planner ``overrides`` (population, iterations, variant) only mean something
    for a mission YAML; giving them with a finished plan file is a UsageError rather than silently ignored.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix in (".plan", ".waypoints"):
        if planner is not None or seed is not None or any(v is not None for v in overrides.values()):
            raise UsageError(f"{path}: planner options (--planner, --seed, ...) apply to mission YAML files, "
                             f"not to a finished {suffix} file")
        reader, what = (plan_from_json, "plan file") if suffix == ".plan" else (wpl_to_plan, "waypoints file")
        make = functools.partial(reader, read_text_file(path, what), source=str(path))
    else:
        make = functools.partial(_compiled, path, _planned(path, planner, seed, overrides), planner=planner, seed=seed)
    return MissionSource(path, make(autopilot=autopilot), make)


def _planned(path: Path, planner: str | None, seed: int | None, overrides: dict[str, object]) -> "PipelineResult":
    """The mission YAML at ``path``, planned."""
    if path.suffix.lower() not in MISSION_SUFFIXES:
        raise UsageError(f"{path}: unknown mission source type {path.suffix or '(no extension)'!r} "
                         "(expected .yaml, .yml, .plan or .waypoints)")
    spec = load_mission(path)
    from ..pipeline import run_pipeline  # lazy: planning pulls in the heavy planner stack

    return run_pipeline(spec, planner=planner, seed=seed, **overrides)


def load_mission_plan(path: str | Path, *, autopilot: str | None = None, planner: str | None = None,
                      seed: int | None = None, **overrides: object) -> MissionPlan:
    """The validated MissionPlan that ``path`` describes, for ``autopilot`` (see :func:`open_mission`)."""
    return open_mission(path, autopilot=autopilot, planner=planner, seed=seed, **overrides).default
