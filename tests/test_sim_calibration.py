"""The simulated vehicle's calibration against the SITL autopilots, on the vehicle model itself (no link).

The ``px4-sih`` profile reproduces what PX4 SIH did on this machine (hover wander, lag with and without
velocity feed-forward, distance from a straight line) within a factor 1.5, the ``ardupilot-sitl``
profile ArduPilot SITL's Map 1 flight, and ``ideal`` stays ideal. Everything is seeded: the same figures
on every run. The experiments and the SITL figures are in :mod:`uavgso.sim.calibration`.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from uavgso.sim.calibration import SITL_FIGURES, fly, hold, hover_figures, liftoff_figures, run_experiments
from uavgso.sim.config import PROFILES, SimConfig, resolve_profile
from uavgso.sim.dynamics import DelayLine, GaussMarkov
from uavgso.pipeline import run_pipeline

FACTOR = 1.5
SEEDS = range(5)
PX4 = SITL_FIGURES["px4-sih"]


def mean(runs: list[dict[str, float]], key: str) -> float:
    return float(np.mean([r[key] for r in runs]))


@pytest.fixture(scope="module")
def px4_runs() -> list[dict[str, float]]:
    return [run_experiments(SimConfig.profile("px4-sih"), seed, liftoff=False) for seed in SEEDS]


@pytest.mark.parametrize("key", ["hover_max_m", "hover_rms_m", "lag_ff_s", "lag_pos_s", "line_rms_ff_m",
                                 "line_max_ff_m", "time_error_rms_ff_m", "time_error_max_ff_m"])
def test_px4_sih_profile_is_within_a_factor_1_5_of_px4_sitl(px4_runs, key):
    lo, hi = PX4[key]
    value = mean(px4_runs, key)
    assert lo / FACTOR <= value <= hi * FACTOR, f"{key}: {value:.3f}, PX4 SIH {lo}-{hi}"


def test_px4_sih_lags_like_px4_with_and_without_velocity_feed_forward(px4_runs):
    # without feed-forward the position loop adds 1 / MPC_XY_P (1.05 s) to the delay
    assert mean(px4_runs, "lag_pos_s") - mean(px4_runs, "lag_ff_s") == pytest.approx(1 / 0.95, abs=0.25)


def test_px4_sih_truth_wanders_more_than_the_estimate(px4_runs):
    """The reported position is what the vehicle holds; the truth strays by the estimator's position bias."""
    lo, hi = PX4["hover_true_h_max_m"]
    truth = mean(px4_runs, "hover_true_h_max_m")
    assert truth > mean(px4_runs, "hover_max_m") and lo / FACTOR <= truth <= hi * FACTOR


def test_px4_sih_liftoff_jump_and_low_hover():
    runs = [liftoff_figures(SimConfig.profile("px4-sih"), seed) for seed in range(3)]
    assert all(0.5 <= r["liftoff_jump_m"] <= 1.5 + 1e-9 for r in runs)  # "jumps by up to 1.5 m"
    for key in ("liftoff_settle_s", "low_hover_max_m"):
        lo, hi = PX4[key]
        assert lo / FACTOR <= mean(runs, key) <= hi * FACTOR, key


def test_ideal_stays_ideal():
    f = run_experiments(SimConfig.profile("ideal"), 0)
    assert f["hover_max_m"] < 1e-9 and f["hover_true_h_max_m"] < 1e-9 and f["hover_height_vs_truth_max_m"] < 1e-9
    assert f["line_max_ff_m"] < 1e-9 and f["line_max_pos_m"] < 1e-9
    assert f["lag_ff_s"] <= 0.03 and f["time_error_max_ff_m"] < 0.05  # only the 20 Hz sample-and-hold
    assert f["lag_pos_s"] <= 0.4  # 1 / position_gain (3): a stiff vehicle
    assert f["liftoff_jump_m"] == 0 and f["low_hover_max_m"] < 1e-9
    assert SimConfig.profile("ideal") == SimConfig() and not SimConfig().drifts


def test_figures_are_the_same_for_the_same_seed_and_differ_between_seeds():
    config = SimConfig.profile("px4-sih")
    hover = hold((0.0, 0.0, -3.0))
    a = fly(config, hover, 5.0, seed=7, warmup_s=5.0)
    b = fly(config, hover, 5.0, seed=7, warmup_s=5.0)
    assert np.array_equal(a.est, b.est) and np.array_equal(a.true, b.true)
    assert hover_figures(fly(config, hover, 5.0, seed=8, warmup_s=5.0)) != hover_figures(a)


@pytest.fixture(scope="module")
def map1_legs_ned(map1_flight) -> list[tuple[float, float, float]]:
    """The Map 1 flight plan's waypoints (ENU) as NED legs, flown rest to rest as on ArduPilot SITL."""
    return [(float(y), float(x), float(-z)) for x, y, z in run_pipeline(map1_flight).waypoints]


def test_ardupilot_sitl_profile_flies_map1_like_ardupilot_sitl(map1_legs_ned):
    ap = SITL_FIGURES["ardupilot-sitl"]
    runs = [run_experiments(SimConfig.profile("ardupilot-sitl"), seed, liftoff=False, map1_legs_ned=map1_legs_ned)
            for seed in range(3)]
    for key in ("map1_time_error_rms_m", "map1_path_rms_m"):
        lo, hi = ap[key]
        assert lo / FACTOR <= mean(runs, key) <= hi * FACTOR, key
    for key in ("map1_time_error_max_m", "map1_path_max_m"):  # the extreme of one flight: within a factor 2
        lo, hi = ap[key]
        assert lo / 2 <= mean(runs, key) <= hi * 2, key
    # and it tracks far better than PX4 SIH
    assert mean(runs, "hover_max_m") < 0.2 and mean(runs, "lag_ff_s") < 0.15


def test_gauss_markov_is_stationary_with_its_variance_and_correlation_time():
    tau = 1.0
    gm = GaussMarkov(tau, 2, np.random.default_rng(3))
    xs = np.array([list(gm.at(k * 0.01)) for k in range(200_000)])
    assert xs.var(axis=0) == pytest.approx([1.0, 1.0], abs=0.15)
    lag = int(tau / 0.01)
    corr = [np.corrcoef(xs[:-lag, i], xs[lag:, i])[0, 1] for i in range(2)]
    assert corr == pytest.approx([math.exp(-1)] * 2, abs=0.05)


def test_smoothed_gauss_markov_keeps_unit_variance_and_is_smooth():
    gm = GaussMarkov(4.0, 1, np.random.default_rng(5), smooth_s=1.0)
    xs = np.array([gm.at(k * 0.01)[0] for k in range(200_000)])
    assert xs.var() == pytest.approx(1.0, abs=0.2)
    rough = GaussMarkov(4.0, 1, np.random.default_rng(5))
    ys = np.array([rough.at(k * 0.01)[0] for k in range(20_000)])
    assert np.std(np.diff(xs[:20_000])) < 0.2 * np.std(np.diff(ys))  # no 10 ms jitter


def test_drift_is_a_function_of_vehicle_time_not_of_how_often_it_is_asked():
    regular = GaussMarkov(2.0, 3, np.random.default_rng(11), smooth_s=0.5)
    irregular = GaussMarkov(2.0, 3, np.random.default_rng(11), smooth_s=0.5)
    times = np.cumsum(np.random.default_rng(0).uniform(0.001, 0.2, 400))
    for t in times:
        want = None
        for k in range(regular.k + 1, int(math.floor(t / 0.01 + 1e-9)) + 1):
            want = list(regular.at(k * 0.01))
        got = list(irregular.at(float(t)))
        if want is not None:
            assert got == want


def test_delay_line_releases_items_late_and_keeps_the_latest():
    line: DelayLine[str] = DelayLine(0.3)
    line.push(0.0, "a")
    line.push(0.1, "b")
    assert line.at(0.2) is None
    assert line.at(0.3) == "a" and line.at(0.35) == "a" and line.at(0.45) == "b" and line.at(9.0) == "b"
    now: DelayLine[str] = DelayLine(0.0)
    now.push(1.0, "x")
    assert now.at(0.0) == "x"


def test_profiles_and_their_validation():
    assert set(PROFILES) == {"ideal", "px4-sih", "ardupilot-sitl"}
    assert resolve_profile("auto", "px4") == "px4-sih" and resolve_profile("auto", "ardupilot") == "ardupilot-sitl"
    px4 = SimConfig.profile("px4-sih", speedup=3.0, seed=9)
    assert px4.speedup == 3.0 and px4.seed == 9 and px4.profile_name == "px4-sih" and px4.drifts
    assert dict(px4.params)["MPC_XY_VEL_MAX"] == 12.0
    with pytest.raises(ValueError, match="unknown simulated-vehicle profile"):
        SimConfig.profile("gazebo")
    with pytest.raises(ValueError, match="setpoint_delay_s"):
        SimConfig(setpoint_delay_s=-0.1)
    with pytest.raises(ValueError, match="max_accel_m_s2"):
        SimConfig(max_accel_m_s2=math.inf)
