"""The drive JointState convention: built and read by joint name, whatever the order."""
import math

import pytest

from forklift_nav.core.drive_joints import DriveJoints, DriveState, JointStateRefused

JOINTS = DriveJoints('steer', 'drive', wheel_radius=0.2)


def test_a_command_round_trips_and_leaves_nan_in_the_unused_fields():
    names, positions, velocities = JOINTS.command(1.0, -0.3)
    assert names == ['steer', 'drive']
    assert math.isnan(positions[1]) and math.isnan(velocities[0])
    assert velocities[1] == pytest.approx(5.0)              # rad/s = v / r_r
    assert JOINTS.read_command(names, positions, velocities) == pytest.approx((1.0, -0.3))


def test_joints_are_found_by_name_not_by_position():
    assert JOINTS.read_command(['drive', 'steer'], [math.nan, 0.4],
                               [2.5, math.nan]) == pytest.approx((0.5, 0.4))
    state = JOINTS.read_feedback(['drive', 'steer'], [12.0, 0.1], [1.0, -0.2])
    assert state == pytest.approx(DriveState(0.2, 0.1, -0.2, 12.0))


def test_feedback_round_trips():
    state = DriveState(v=0.6, delta=-0.2, delta_rate=0.05, wheel_angle=3.0)
    assert JOINTS.read_feedback(*JOINTS.feedback(state)) == pytest.approx(state)


@pytest.mark.parametrize(('names', 'positions', 'velocities', 'kind'), [
    (['steer', 'drive'], [0.0], [0.0, 1.0], 'malformed'),
    (['steer'], [0.0], [1.0], 'malformed'),
    (['steer', 'steer'], [0.0, 0.0], [1.0, 1.0], 'malformed'),
    (['steer', 'wheel'], [0.0, 0.0], [0.0, 1.0], 'unknown_joint'),
    (['steer', 'drive'], [math.nan, 0.0], [0.0, 1.0], 'not_finite'),
    (['steer', 'drive'], [0.0, 0.0], [0.0, math.inf], 'not_finite'),
])
def test_bad_commands_are_refused_with_their_kind(names, positions, velocities, kind):
    with pytest.raises(JointStateRefused) as refused:
        JOINTS.read_command(names, positions, velocities)
    assert refused.value.kind == kind


def test_joint_names_must_be_distinct_and_non_empty():
    for steering, traction in (('a', 'a'), ('', 'b'), ('a', '')):
        with pytest.raises(ValueError):
            DriveJoints(steering, traction, 0.15)
