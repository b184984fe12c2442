"""`FixChecks` and `fix_variances`: plain functions of fixes and times, no device."""
from __future__ import annotations

import math

import pytest

from forklift_nav.core.geometry import Pose2D
from forklift_nav.nav200 import Position
from forklift_nav.nav200.fix_checks import (
    fix_variances,
    FixChecks,
    FixLimits,
    JUMP,
    OUTSIDE,
    REPEAT,
)

LIMITS = FixLimits(x_min=-10.0, x_max=10.0, y_min=-5.0, y_max=5.0, v_max=1.5,
                   yaw_rate_max=1.0, jump_margin=0.2, heading_margin=0.1, scan_period=0.125)


def fix(x: float, y: float = 0.0, theta: float = 0.0) -> tuple[Position, Pose2D]:
    return Position(x, y, theta, 90, 5), Pose2D(x, y, theta)


def checked(t0: float = 0.0) -> FixChecks:
    checks = FixChecks()
    checks.accept(*fix(1.0), t0)
    return checks


def test_the_same_fix_within_one_revolution_is_a_repeat() -> None:
    checks = checked()
    assert checks.problem(*fix(1.0), 0.1, LIMITS) == REPEAT
    # A revolution later the same values are a new measurement (a standing truck).
    assert checks.problem(*fix(1.0), 0.125, LIMITS) is None
    assert checks.problem(*fix(1.001), 0.05, LIMITS) is None


@pytest.mark.parametrize(('x', 'y'), [(10.01, 0.0), (-10.01, 0.0), (0.0, 5.01), (0.0, -5.01)])
def test_a_fix_outside_the_workspace_is_refused(x: float, y: float) -> None:
    assert FixChecks().problem(*fix(x, y), 0.0, LIMITS) == OUTSIDE
    assert checked().problem(*fix(x, y), 100.0, LIMITS) == OUTSIDE


def test_a_jump_the_truck_cannot_make_is_refused_until_time_allows_it() -> None:
    checks = checked()
    # 0.1 s after: 1.5 * 0.1 + 0.2 = 0.35 m are possible.
    assert checks.problem(*fix(1.34), 0.1, LIMITS) is None
    assert checks.problem(*fix(1.36), 0.1, LIMITS) == JUMP
    assert checks.problem(*fix(1.0, 0.36), 0.1, LIMITS) == JUMP
    assert checks.problem(*fix(6.0), 3.2, LIMITS) is None          # 5 m in 3.2 s
    # Heading: 1 rad/s * 0.1 s + 0.1 rad.
    assert checks.problem(*fix(1.0, 0.0, 0.19), 0.1, LIMITS) is None
    assert checks.problem(*fix(1.0, 0.0, -0.21), 0.1, LIMITS) == JUMP
    # Across +-pi the turn is the short way round.
    checks.accept(*fix(1.0, 0.0, math.pi - 0.05), 1.0)
    assert checks.problem(*fix(1.0, 0.0, -math.pi + 0.05), 1.1, LIMITS) is None


def test_the_first_fix_has_nothing_to_jump_from() -> None:
    assert FixChecks().problem(*fix(9.0), 0.0, LIMITS) is None


def test_variances_grow_with_falling_quality_and_the_mount_lever() -> None:
    none = Pose2D(0.0, 0.0, 0.0)
    assert fix_variances(100, 0.01, 0.001, none) == pytest.approx((1e-4, 1e-6))
    assert fix_variances(50, 0.01, 0.001, none) == pytest.approx((4e-4, 4e-6))
    assert fix_variances(0, 0.01, 0.001, none) == pytest.approx((1.0, 1e-2))   # clamped
    xy, yaw = fix_variances(100, 0.01, 0.001, Pose2D(3.0, 4.0, 0.0))
    assert (xy, yaw) == pytest.approx((1e-4 + 25.0 * 1e-6, 1e-6))
