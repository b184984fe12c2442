"""The pose check of `core.pose_check` against wrong fixes: jumps, and offsets that grow in.

Each case runs a batch of the supervised Monte Carlo (`sim.montecarlo.run_batch` with
`sim.fix_offset.FixOffset`): the trucks, their wheel odometry and the NAV200's noise of
Section 5.1, the supervisor fed as the node feeds it. The figures are those of issue 18 and
docs/pose_integrity.md; the honest batches that must stay fault-free are in
`test/sim/test_montecarlo.py`. The test statistics' limits are derived, not tuned: their tests
are here too.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from forklift_nav.core.pose_check import (
    chi2_3_limit,
    CUSUM_LIMIT,
    cusum_limit,
    CUSUM_SLACK,
    FALSE_ALARM,
    WINDOW_LIMIT,
)
from forklift_nav.sim.fix_offset import FixOffset, STANDING
from forklift_nav.sim.montecarlo import BatchResult, random_cases, run_batch

TRUCKS = 20
# Straight at the goal from 12 m: at 1.5 m/s from 1.5 s on, until some 10.5 m.
STRAIGHT = [((-12.0, 0.0, 0.0), (0.0, 0.0, 0.0))] * TRUCKS
# Parked on its goal: it reports reached and stands, the check goes on.
PARKED = [((1.0, 2.0, 0.5), (1.0, 2.0, 0.5))] * TRUCKS


def run(cases: list, **offset: float | str) -> tuple[BatchResult, np.ndarray]:
    """The batch with the offset; and each truck's detection time after the onset [s]."""
    disturb = FixOffset(len(cases), **offset)
    result = run_batch(cases, seed=5, supervised=True, disturb=disturb, duration=20.0)
    return result, result.first_fault_at - disturb.onset


def assert_detected(result: BatchResult, latency: np.ndarray, within: float) -> None:
    """Every truck stopped by the pose check within `within` s, and none reached its goal."""
    assert np.isfinite(latency).all(), latency
    assert (latency <= within + 1e-9).all(), latency
    assert all(f.startswith('pose') for f in result.first_fault), result.first_fault
    assert not result.reached.any()


# --- the three cases of issue 18 ------------------------------------------------------------

def test_half_a_metre_grown_in_along_the_drive_at_full_speed_is_detected() -> None:
    # 0.5 m over 2 s from 4 s on, at 1.5 m/s: it passes 6 sigma of the prediction along the
    # truck (about 0.12 m, the stamp jitter at speed) after 0.48 s.
    result, latency = run(STRAIGHT, along=0.5, at=4.0, ramp=2.0)
    assert_detected(result, latency, 0.48 + 1.0)


def test_a_6_cm_jump_while_the_truck_stands_in_its_final_approach_is_detected() -> None:
    result, latency = run(random_cases(TRUCKS, seed=3), across=0.06, at=STANDING)
    assert_detected(result, latency, 1.0)


def test_a_30_mrad_heading_jump_while_the_truck_stands_is_detected() -> None:
    result, latency = run(random_cases(TRUCKS, seed=3), dtheta=0.03, at=STANDING)
    assert_detected(result, latency, 1.0)


# --- the envelope -----------------------------------------------------------------------------

@pytest.mark.parametrize('offset', [{'along': 0.035}, {'across': 0.035},
                                    {'dtheta': 0.0035}, {'dtheta': -0.0035}])
def test_at_standstill_a_6_sigma_jump_is_detected(offset: dict[str, float]) -> None:
    result, latency = run(PARKED, at=3.0, **offset)
    assert_detected(result, latency, 1.0)


@pytest.mark.parametrize('offset', [{'across': 0.10}, {'across': -0.10}, {'along': 0.12},
                                    {'along': -0.12}])
def test_at_full_speed_a_10_cm_jump_across_and_12_cm_along_are_detected(
        offset: dict[str, float]) -> None:
    # Along, 0.10 m plus what the stamp's jitter explains at 1.5 m/s (docs/pose_integrity.md).
    result, latency = run(STRAIGHT, at=4.0, **offset)
    assert_detected(result, latency, 0.5)


@pytest.mark.parametrize('offset', [{'along': 0.3}, {'across': 0.3}])
def test_a_slow_drift_while_driving_adds_up_to_a_fault(offset: dict[str, float]) -> None:
    # 0.3 m over 5 s, 7 m rolled: 4 cm per metre, four times the wheel slip's sigma along,
    # under any single fix's limit at every fix.
    result, latency = run(STRAIGHT, at=2.0, ramp=5.0, **offset)
    assert_detected(result, latency, 5.0)


def test_an_offset_below_the_noise_at_standstill_is_not_a_fault() -> None:
    result, latency = run(PARKED, along=0.005, at=3.0)
    assert int(result.faults.sum()) == 0 and np.isnan(latency).all()


# --- the limits follow from the false-alarm rate ---------------------------------------------

def test_the_window_limit_is_the_chi_square_quantile_of_the_false_alarm_rate() -> None:
    # P(chi2_3 > x) = erfc(sqrt(x/2)) + sqrt(2x/pi) exp(-x/2): the tabulated 16.27 at 1e-3.
    assert chi2_3_limit(1e-3) == pytest.approx(16.266, abs=1e-3)
    assert pytest.approx(chi2_3_limit(FALSE_ALARM)) == WINDOW_LIMIT


def test_the_cusum_limit_gives_its_run_length_without_a_fault() -> None:
    # Siegmund's approximation at the textbook point: k = 0.5, h = 5 gives about 930 samples.
    h = cusum_limit(0.5, 930.0)
    assert h == pytest.approx(5.0, abs=0.05)
    rng = np.random.default_rng(1)
    z = rng.standard_normal(200_000)
    g, alarms = 0.0, 0
    for value in z.tolist():
        g = max(0.0, g + value - CUSUM_SLACK)
        if g > CUSUM_LIMIT:
            alarms, g = alarms + 1, 0.0
    assert alarms == 0 and math.isfinite(CUSUM_LIMIT)
