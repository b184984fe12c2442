"""Wheel odometry against the kinematics (16)-(18) of the simulator's body, without DDS."""
from __future__ import annotations

import math

import pytest

from forklift_nav.core.drive_joints import DriveState
from forklift_nav.core.geometry import compose, Pose2D, relative
from forklift_nav.core.odometry import EXTRAPOLATE, HISTORY, WheelOdometry
from forklift_nav.sim.plant import Body, PlantParams

PLANT = PlantParams.from_config()
R = PLANT.wheel_radius
FEEDBACK = 0.04          # [s] the PLC's feedback period


def roll_along(v: float, delta_of_t, seconds: float) -> tuple[WheelOdometry, Body]:
    """A body (no slip) and the odometry of its wheel, sampled every FEEDBACK."""
    body = Body(PLANT, 0.0, 0.0, 0.0, slip=False)
    odometry = WheelOdometry(PLANT.wheelbase)
    wheel, h = 0.0, 0.001
    for k in range(round(seconds / FEEDBACK) + 1):
        t = k * FEEDBACK
        odometry.update(DriveState(v, delta_of_t(t), 0.0, wheel), R, round(t * 1e9))
        for _ in range(round(FEEDBACK / h)):
            body.advance(v, delta_of_t(t), h)
            wheel += v * h / R
    return odometry, body


@pytest.mark.parametrize('delta', [0.0, 0.3, -0.6])
def test_odometry_follows_the_body_on_arcs(delta: float) -> None:
    odometry, body = roll_along(1.0, lambda t: delta, 4.0)
    last = odometry.latest
    # The body moved on for one feedback period after the last sample.
    moved = odometry.at(last.stamp_ns + round(FEEDBACK * 1e9))
    assert moved.pose == pytest.approx((body.x, body.y, body.theta), abs=2e-3)
    assert moved.distance == pytest.approx(4.04 * math.cos(delta), rel=1e-3)


def test_turning_in_place_turns_and_rolls_nowhere() -> None:
    odometry, _ = roll_along(0.5, lambda t: 0.5 * math.pi, 2.0)
    pose = odometry.latest.pose
    assert math.hypot(pose.x, pose.y) < 1e-9 and odometry.latest.distance < 1e-9
    assert pose.theta == pytest.approx(-0.5 * 2.0 / PLANT.wheelbase, rel=1e-6)   # (18)
    assert odometry.latest.turned == pytest.approx(abs(pose.theta))


def test_a_gap_in_the_feedback_still_counts_what_the_wheel_rolled() -> None:
    odometry = WheelOdometry(PLANT.wheelbase)
    odometry.update(DriveState(1.0, 0.0, 0.0, 0.0), R, 0)
    odometry.update(DriveState(0.0, 0.0, 0.0, 3.0 / R), R, 5 * 10**9)   # 5 s later, 3 m on
    assert odometry.latest.pose.x == pytest.approx(3.0)


def test_at_interpolates_and_extrapolates_only_a_little() -> None:
    odometry = WheelOdometry(PLANT.wheelbase)
    odometry.update(DriveState(1.0, 0.0, 0.0, 0.0), R, 0)
    odometry.update(DriveState(1.0, 0.0, 0.0, 0.1 / R), R, 100_000_000)
    assert odometry.at(50_000_000).pose.x == pytest.approx(0.05)
    assert odometry.at(-1).pose.x == 0.0
    late = odometry.at(100_000_000 + 10 * 10**9)                       # 10 s without feedback
    assert late.pose.x == pytest.approx(0.1 + EXTRAPOLATE)


def test_the_history_is_bounded() -> None:
    odometry = WheelOdometry(PLANT.wheelbase)
    for k in range(1000):
        odometry.update(DriveState(0.0, 0.0, 0.0, 0.0), R, k * 40_000_000)
    assert odometry.at(0).stamp_ns >= (999 * 0.04 - HISTORY) * 1e9


def test_relative_and_compose_are_inverse() -> None:
    a, b = Pose2D(1.0, -2.0, 0.7), Pose2D(-0.5, 3.0, -2.0)
    assert compose(a, relative(a, b)) == pytest.approx(b)


def test_what_the_controller_steers_by_does_not_wait_for_later_samples():
    """`known_at` gives the same before and after a later sample arrives; `at` may not."""
    odometry = WheelOdometry(1.3)
    for k in range(5):
        odometry.update(DriveState(1.0, 0.2, 0.0, k * 0.04 / 0.15), 0.15, round(k * 0.04e9))
    stamp = round(0.18e9)                      # between the 5th sample and a 6th to come
    before = odometry.known_at(stamp)
    odometry.update(DriveState(0.5, -0.2, 0.0, 0.2 / 0.15 + 0.02), 0.15, round(0.2e9))
    assert odometry.known_at(stamp) == before
    assert odometry.at(stamp) != before


def test_measured_at_gives_nothing_where_the_wheels_did_not_measure() -> None:
    odometry = WheelOdometry(PLANT.wheelbase)
    for k, t in enumerate((0.0, 0.04, 0.08, 1.68, 1.72)):    # a 1.6 s gap between 0.08 and 1.68
        odometry.update(DriveState(1.0, 0.0, 0.0, k * 0.04 / R), R, round(t * 1e9))
    assert odometry.measured_at(round(0.06e9)) == odometry.at(round(0.06e9))
    assert odometry.measured_at(round(1.70e9)) == odometry.at(round(1.70e9))
    assert odometry.measured_at(round(1.0e9)) is None                  # inside the gap
    assert odometry.measured_at(round((1.72 + EXTRAPOLATE) * 1e9)) is not None
    assert odometry.measured_at(round((1.73 + EXTRAPOLATE) * 1e9)) is None
    assert odometry.measured_at(-1) is None
    assert WheelOdometry(PLANT.wheelbase).measured_at(0) is None


def test_began_after_tells_a_stamp_just_before_the_first_sample() -> None:
    odometry = WheelOdometry(PLANT.wheelbase)
    assert not odometry.began_after(0)                                  # no sample yet
    start = 10**9
    for k in range(100):                                       # 4 s: the first no longer kept
        odometry.update(DriveState(0.0, 0.0, 0.0, 0.0), R, start + k * 40_000_000)
    assert odometry.began_after(start - 15_000_000)
    assert odometry.began_after(start - round(EXTRAPOLATE * 1e9))
    assert not odometry.began_after(start - round(EXTRAPOLATE * 1e9) - 1)    # older than that
    assert not odometry.began_after(start) and not odometry.began_after(start + 1)
    assert odometry.measured_at(start + 1) is None             # before the history: not this
