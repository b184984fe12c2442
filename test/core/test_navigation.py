"""Navigation variables (34)-(36), regions (37)-(38) and the pose helpers."""
import math

import numpy as np
import pytest

from forklift_nav.core.geometry import (
    is_planar_unit_quaternion,
    Pose2D,
    quaternion_to_yaw,
    wrap_angle,
    yaw_to_quaternion,
)
from forklift_nav.core.navigation import (
    BACKWARD,
    FORWARD,
    goal_region,
    navigation_variables,
    virtual_angles,
)


def test_wrap_angle_range():
    for a in np.linspace(-20, 20, 401):
        w = wrap_angle(a)
        assert -math.pi <= w < math.pi
        assert math.isclose(math.sin(w), math.sin(a), abs_tol=1e-12)
        assert math.isclose(math.cos(w), math.cos(a), abs_tol=1e-12)


def test_quaternion_round_trip():
    for yaw in np.linspace(-3.1, 3.1, 63):
        q = yaw_to_quaternion(yaw)
        assert is_planar_unit_quaternion(*q)
        assert quaternion_to_yaw(*q) == pytest.approx(yaw)
    assert not is_planar_unit_quaternion(0.0, 0.0, 0.0, 0.5)
    assert not is_planar_unit_quaternion(0.7071, 0.0, 0.0, 0.7071)


def test_navigation_variables_of_a_known_pose():
    # Goal at the origin heading +x; truck at (3, 3) heading +x: the goal is behind-right.
    nav = navigation_variables(Pose2D(3.0, 3.0, 0.0), Pose2D(0.0, 0.0, 0.0))
    assert nav.rho == pytest.approx(math.hypot(3, 3))                      # (34)
    assert nav.alpha == pytest.approx(-0.75 * math.pi)                      # (35)
    assert nav.phi == pytest.approx(0.75 * math.pi)                         # (36)
    assert nav.heading_error == pytest.approx(wrap_angle(nav.alpha + nav.phi))
    assert goal_region(nav.alpha) == BACKWARD                               # (38)


def test_heading_error_splits_into_alpha_and_phi():
    rng = np.random.default_rng(1)
    for _ in range(500):
        pose = Pose2D(*rng.uniform(-5, 5, 2), rng.uniform(-math.pi, math.pi))
        goal = Pose2D(*rng.uniform(-5, 5, 2), rng.uniform(-math.pi, math.pi))
        nav = navigation_variables(pose, goal)
        assert wrap_angle(nav.alpha + nav.phi - nav.heading_error) == pytest.approx(
            0.0, abs=1e-9)


def test_regions_37_38():
    assert goal_region(0.0) == FORWARD
    assert goal_region(1.5) == FORWARD
    assert goal_region(-1.6) == BACKWARD
    assert goal_region(math.pi) == BACKWARD
    assert goal_region(0.5 * math.pi) == FORWARD      # the boundary is taken as forward


def test_virtual_angles_of_the_rear_target_are_zero():
    assert virtual_angles(math.pi, math.pi, BACKWARD) == pytest.approx((0.0, 0.0))
    assert virtual_angles(-math.pi + 0.1, math.pi - 0.2, BACKWARD) == pytest.approx((0.1, -0.2))
    assert virtual_angles(0.3, -0.2, FORWARD) == (0.3, -0.2)


def test_node_params_follow_rcl_section_order(tmp_path):
    from forklift_nav.params.params_file import node_params
    f = tmp_path / 'p.yaml'
    f.write_text('/**: {ros__parameters: {a: 1, b: 1, c: 1, d: 1}}\n'
                 '/**/n: {ros__parameters: {b: 2, c: 2, d: 2}}\n'
                 'n: {ros__parameters: {c: 3}}\n'
                 '/t1: {n: {ros__parameters: {d: 4}}}\n'
                 '/t2/n: {ros__parameters: {d: 5}}\n')
    assert node_params('n', f) == {'a': 1, 'b': 2, 'c': 3, 'd': 2}
    assert node_params('n', f, '/t1') == {'a': 1, 'b': 2, 'c': 2, 'd': 4}
    assert node_params('n', f, 't2') == {'a': 1, 'b': 2, 'c': 2, 'd': 5}
    assert node_params('other', f) == {'a': 1, 'b': 1, 'c': 1, 'd': 1}
