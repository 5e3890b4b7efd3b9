"""A real site on the real autopilots: missions/sites/fenced (buildings and a no-fly zone from GeoJSON, a
QGroundControl fence with an inclusion polygon and an exclusion circle) exported to a .plan and uploaded with
its fences, read back identical (issue 11)."""

from __future__ import annotations

from collections import Counter
from pathlib import Path
from typing import Callable

from uavgso.autopilot.mavlink import MavCmd
from uavgso.autopilot.profiles import ARDUPILOT, PX4
from uavgso.link.verify import diff_items
from uavgso.mission.planfile import read_plan

from .conftest import ROOT

SITE = ROOT / "missions" / "sites" / "fenced" / "site.yaml"
FENCE_KINDS = (MavCmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION, MavCmd.NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
               MavCmd.NAV_FENCE_CIRCLE_EXCLUSION)


def upload_the_fenced_site(link: str, autopilot: str, tmp_path: Path, uavgso_cli: Callable) -> None:
    """Export the site for ``autopilot``, upload the .plan on ``link``, download it, compare, clear."""
    exported_file = tmp_path / f"site-{autopilot}.plan"
    exported = uavgso_cli("export", str(SITE), "-o", str(exported_file), "--autopilot", autopilot, timeout_s=300)
    assert exported.returncode == 0, exported.stderr
    plan = read_plan(exported_file)
    kinds = Counter(item.command for item in plan.fence)
    # the bounds' inclusion polygon and the .plan's, the GeoJSON no-fly polygon, the .plan's exclusion circle
    assert all(kinds[kind] > 0 for kind in FENCE_KINDS), kinds

    up = uavgso_cli("upload", str(exported_file), "--connection", link)
    assert up.returncode == 0, up.stderr
    assert f"{len(plan.fence)} fence items" in up.stdout and up.stdout.rstrip().endswith("(verified)")

    onboard_file = tmp_path / f"onboard-{autopilot}.plan"
    down = uavgso_cli("download", "--connection", link, "-o", str(onboard_file))
    assert down.returncode == 0, down.stderr
    onboard = read_plan(onboard_file)
    profile = PX4 if autopilot == "px4" else ARDUPILOT
    assert diff_items(plan.fence, onboard.fence, profile=profile) == []
    assert diff_items(plan.mission, onboard.mission, skip_home=autopilot == "ardupilot", profile=profile) == []

    cleared = uavgso_cli("clear", "--connection", link)
    assert cleared.returncode == 0, cleared.stderr
