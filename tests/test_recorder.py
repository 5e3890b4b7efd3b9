"""The witness's heights: above the ground where the vehicle stood just before it took off."""

from __future__ import annotations

import numpy as np

from uavgso.link.connection import Connection
from uavgso.link.recorder import TrackRecorder
from uavgso.spec import Home

HOME = Home(lat_deg=47.397742, lon_deg=8.545594, alt_amsl_m=488.0)


def recorder_with(alts_mm: list[int], rate_hz: float = 10.0) -> TrackRecorder:
    rec = TrackRecorder(Connection("udpin:127.0.0.1:0"), HOME)  # never opened: rows are filled in directly
    rec._rows["GLOBAL_POSITION_INT"] = [(i / rate_hz, 473977420, 85455940, alt) for i, alt in enumerate(alts_mm)]
    return rec


def test_heights_are_above_the_ground_just_before_liftoff():
    # the estimate drifts 0.4 m down while the vehicle stands (5 s), then it climbs to 2 m
    standing = list(np.linspace(487_600, 487_200, 50).astype(int))
    climb = list(np.linspace(487_200, 489_200, 20).astype(int))
    track = recorder_with(standing + climb).track()
    assert abs(track.enu[-1, 2] - 2.0) < 0.1  # the median of the last 2 s on the ground, drift and all
    assert abs(track.enu[0, 2] - 0.4) < 0.1  # the first fixes were 0.4 m above that ground


def test_a_vehicle_that_never_took_off_is_measured_from_its_first_fixes():
    track = recorder_with([487_000] * 30).track()
    assert np.allclose(track.enu[:, 2], 0.0)


def test_the_truth_is_the_simulators_source_that_came():
    import pytest

    rec = TrackRecorder(Connection("udpin:127.0.0.1:0"), HOME,
                        sources=("GLOBAL_POSITION_INT", "HIL_STATE_QUATERNION", "SIM_STATE"))
    assert rec.truth() is None  # nothing came yet
    rec._rows["HIL_STATE_QUATERNION"] = [(i / 10, 473977420, 85455940, 488_000 + 100 * i) for i in range(30)]
    truth = rec.truth()
    assert truth is not None and len(truth) == 30 and len(rec.track()) == 0
    with pytest.raises(ValueError, match="unknown position sources"):
        TrackRecorder(Connection("udpin:127.0.0.1:0"), HOME, sources=("ATTITUDE",))
