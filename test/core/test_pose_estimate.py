"""The final approach's estimate: standing fixes averaged, moves carried by the odometry."""
import math

import numpy as np
import pytest

from forklift_nav.core.geometry import Pose2D
from forklift_nav.core.pose_estimate import (
    fixes_needed,
    PoseEstimate,
    SHARE,
    supported_tolerance,
    Z_XY,
)

SIGMA_XY, SIGMA_THETA = 0.01 / math.sqrt(3.0), 0.001 / math.sqrt(3.0)   # Section 5.1's noise
SLIP = 0.01     # pose_check.wheel_slip and heading_slip, as shipped


def test_the_bound_falls_as_one_over_root_n_and_the_mean_is_the_average():
    rng = np.random.default_rng(1)
    fixes = [Pose2D(1.0 + dx, 2.0 + dy, 0.5 + dt) for dx, dy, dt in
             rng.uniform(-1.0, 1.0, (100, 3)) * (0.01, 0.01, 0.001)]
    estimate = PoseEstimate(SIGMA_XY, SIGMA_THETA, SLIP, SLIP)
    assert estimate.pose is None and estimate.bound_xy == math.inf
    for fix in fixes:
        estimate.fuse(fix)
    assert estimate.bound_xy == pytest.approx(Z_XY * SIGMA_XY / 10.0)
    mean = np.mean(np.array(fixes), axis=0)
    assert estimate.pose == pytest.approx(tuple(mean), abs=1e-12)
    assert math.hypot(estimate.pose.x - 1.0, estimate.pose.y - 2.0) <= estimate.bound_xy


def test_a_move_carries_the_mean_in_the_truck_frame_and_costs_its_drift():
    estimate = PoseEstimate(SIGMA_XY, SIGMA_THETA, SLIP, SLIP)
    estimate.fuse(Pose2D(1.0, 1.0, 0.5 * math.pi))
    before = estimate.var_xy
    estimate.carry(Pose2D(0.5, 0.0, 0.0))           # half a metre straight ahead: +y here
    assert estimate.pose == pytest.approx((1.0, 1.5, 0.5 * math.pi))
    assert estimate.var_xy == pytest.approx(before + (SLIP * 0.5) ** 2)
    estimate.fuse(Pose2D(1.0, 1.4, 0.5 * math.pi))  # the next fix pulls by the Kalman gain
    gain = estimate.var_xy / SIGMA_XY ** 2
    assert 1.4 < estimate.pose.y < 1.5 and gain < 1.0


@pytest.mark.parametrize('tolerance', [0.02, 0.005, 0.002])
def test_the_fixes_needed_reach_the_share_of_the_tolerance(tolerance):
    n = fixes_needed(tolerance, SIGMA_XY, Z_XY)
    assert Z_XY * SIGMA_XY / math.sqrt(n) <= SHARE * tolerance
    assert Z_XY * SIGMA_XY / math.sqrt(n - 1) > SHARE * tolerance or n == 1
    assert supported_tolerance(n, SIGMA_XY, Z_XY) <= tolerance


def test_a_fix_taken_while_moving_counts_with_the_blur_of_its_stamp():
    """Speed x stamp jitter more sigma: 1 m/s x 0.01 s weighs a fix as 11.5 mm, not 5.8 mm."""
    blur = 1.0 * 0.01
    standing, moving = (PoseEstimate(SIGMA_XY, SIGMA_THETA, SLIP, SLIP) for _ in range(2))
    for estimate, fix_blur in ((standing, 0.0), (moving, blur)):
        estimate.fuse(Pose2D(0.0, 0.0, 0.0))
        estimate.fuse(Pose2D(0.01, 0.0, 0.0), fix_blur)
    assert moving.var_xy > standing.var_xy
    # The Kalman weight of the blurred fix: var / (var + sigma^2 + blur^2).
    weight = SIGMA_XY ** 2 / (2 * SIGMA_XY ** 2 + blur ** 2)
    assert moving.pose.x == pytest.approx(0.01 * weight)
    assert standing.pose.x == pytest.approx(0.005)
