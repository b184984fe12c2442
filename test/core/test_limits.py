"""Truck limits: curvature kept, steering rate and error, speed and acceleration."""
import itertools
import math

import pytest

from forklift_nav.core.control_laws import DriveCommand
from forklift_nav.core.limits import limit_command, Limits

LIMITS = Limits(v_max=1.5, a_max=1.0, delta_max=0.5 * math.pi, delta_rate_max=1.5,
                steering_error_max=0.35, turn_rate_max=0.6, fault_deceleration=1.5)
T = 0.1


def test_a_fast_command_is_scaled_and_keeps_its_curvature():
    cmd = limit_command(DriveCommand(4.0, 0.4), DriveCommand(1.5, 0.4), LIMITS, T)
    assert cmd == DriveCommand(1.5, 0.4)          # curvature -tan(delta)/l unchanged


def test_acceleration_and_deceleration_are_limited():
    stop, one = DriveCommand(0.0, 0.0), DriveCommand(1.0, 0.0)
    assert limit_command(one, stop, LIMITS, T).v == pytest.approx(0.1)
    assert limit_command(stop, one, LIMITS, T).v == pytest.approx(0.9)
    assert limit_command(DriveCommand(-1.0, 0.0), stop, LIMITS, T).v == pytest.approx(-0.1)


def test_the_steering_rate_is_limited_and_the_wheel_waits_for_the_steering():
    cmd = limit_command(DriveCommand(1.0, 1.5), DriveCommand(0.0, 0.0), LIMITS, T)
    assert cmd.delta == pytest.approx(0.15)
    assert cmd.v == 0.0                      # 1.35 rad off: no speed yet
    near = limit_command(DriveCommand(1.0, 0.2), DriveCommand(0.5, 0.1), LIMITS, T)
    assert near.delta == pytest.approx(0.2)
    assert near.v == pytest.approx(0.6)      # on target: only the acceleration limit


def test_speed_falls_smoothly_with_the_steering_error():
    speeds = [limit_command(DriveCommand(1.0, e), DriveCommand(1.0, 0.0), Limits(
        v_max=1.5, a_max=100.0, delta_max=1.5, delta_rate_max=1e-9, steering_error_max=0.35,
        turn_rate_max=0.6, fault_deceleration=1.5), T).v for e in (0.0, 0.1, 0.2, 0.3, 0.35, 0.5)]
    assert speeds[0] == pytest.approx(1.0)
    assert all(a > b for a, b in itertools.pairwise(speeds))
    assert speeds[4] == pytest.approx(0.0, abs=1e-9) and speeds[5] == 0.0


def test_the_steering_angle_limit_applies():
    narrow = Limits(v_max=1.5, a_max=1.0, delta_max=0.5, delta_rate_max=100.0,
                    steering_error_max=1.5, turn_rate_max=0.6, fault_deceleration=1.5)
    assert limit_command(DriveCommand(0.5, 1.2), DriveCommand(0.5, 0.0), narrow, T).delta == 0.5


@pytest.mark.parametrize('bad', [{'v_max': 0.0}, {'a_max': -1.0}, {'delta_max': 2.0},
                                 {'delta_rate_max': math.nan}])
def test_bad_limits_are_refused(bad):
    values = {'v_max': 1.5, 'a_max': 1.0, 'delta_max': 1.5, 'delta_rate_max': 1.5,
              'steering_error_max': 0.35, 'turn_rate_max': 0.6, 'fault_deceleration': 1.5}
    with pytest.raises(ValueError):
        Limits(**{**values, **bad})
