"""Reading a mission file: YAML -> a validated ``MissionSpec`` with its site inputs resolved.

``uavgso.spec`` holds the schema; site inputs (``obstacles_from``: GeoJSON buildings and no-fly zones, a
``.plan`` fence; geodetic start and goal; ``bounds: auto``) are resolved here by ``uavgso.sites.resolve``,
which builds on the schema, so that the schema never imports the site readers.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from .errors import MissionFileError
from .files import read_text_file
from .spec import MissionSpec, validate_mission


def parse_mission(data: Any, source: str = "<mission>", base_dir: str | Path | None = None) -> MissionSpec:
    """Validate a decoded mission mapping and resolve its site inputs (files named relative to ``base_dir``,
    default the working directory); raise MissionFileError naming the bad key, file or feature."""
    spec = validate_mission(data, source)
    if not (spec.has_site_inputs or spec.is_site):
        return spec
    from .sites.resolve import resolve_site  # lazy: site files pull in shapely

    return resolve_site(spec, Path(base_dir) if base_dir is not None else Path.cwd(), source)


def load_mission(path: str | Path) -> MissionSpec:
    """Read and validate a mission YAML file."""
    path = Path(path)
    text = read_text_file(path, "mission file")
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        raise MissionFileError(f"{path}: not valid YAML{where}") from None
    except RecursionError:
        raise MissionFileError(f"{path}: not a mission file (YAML nested too deeply to read)") from None
    return parse_mission(data, str(path), path.parent)
