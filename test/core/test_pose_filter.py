"""The laws' pose: fixes blended with the odometry's motion (core.pose_filter)."""
import math

import numpy as np
import pytest

from forklift_nav.core.geometry import compose, Pose2D
from forklift_nav.core.pose_filter import GAIN, PoseFilter


def test_the_first_fix_is_taken_as_it_is_and_a_reset_forgets():
    blend = PoseFilter()
    assert blend.update(Pose2D(1.0, 2.0, 0.3), Pose2D(5.0, 0.0, 0.0)) == (1.0, 2.0, 0.3)
    blend.reset()
    assert blend.update(Pose2D(-1.0, 0.0, 0.0), Pose2D(0.0, 0.0, 0.0)) == (-1.0, 0.0, 0.0)


def test_a_truck_driving_as_its_wheels_say_is_followed_without_lag():
    blend, truth = PoseFilter(), Pose2D(0.0, 0.0, 0.2)
    step = Pose2D(0.12, 0.0, 0.03)                   # an arc: 0.12 m and 0.03 rad a sample
    blend.update(truth, step)
    for _ in range(40):
        truth = compose(truth, step)
        assert blend.update(truth, step) == pytest.approx(tuple(truth), abs=1e-12)


def test_the_fixes_noise_falls_to_the_filters_share():
    """Uniform +-0.01 m per axis (Section 5.1): sigma 5.8 mm, blended sqrt(G / (2 - G))."""
    rng = np.random.default_rng(3)
    blend, errors = PoseFilter(), []
    for dx, dy in rng.uniform(-0.01, 0.01, (4000, 2)):
        pose = blend.update(Pose2D(2.0 + dx, -1.0 + dy, 0.0), Pose2D(0.0, 0.0, 0.0))
        errors.append(pose.x - 2.0)
    ratio = np.std(errors[100:]) / (0.01 / math.sqrt(3.0))
    assert ratio == pytest.approx(math.sqrt(GAIN / (2.0 - GAIN)), rel=0.1)


def test_what_the_wheels_miss_is_forgotten_within_a_few_fixes():
    """The slip of Section 5.1 moves O_b where the odometry does not: the fixes pull it back."""
    blend = PoseFilter()
    blend.update(Pose2D(0.0, 0.0, 0.0), Pose2D(0.0, 0.0, 0.0))
    offsets = [blend.update(Pose2D(0.0, 0.05, 0.0), Pose2D(0.0, 0.0, 0.0)).y for _ in range(8)]
    assert offsets == pytest.approx([0.05 * (1.0 - (1.0 - GAIN) ** n) for n in range(1, 9)])
    assert 0.05 - offsets[-1] < 0.01                  # 1 cm left of 5 cm after 8 fixes (1 s)
