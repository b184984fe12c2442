"""The bag library without its command line: the fast CDR decoders and `replay`."""
from __future__ import annotations

import math
from pathlib import Path

from bag_fixtures import NAMESPACE, write_drive_bag
from geometry_msgs.msg import PoseStamped
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState

from forklift_nav.bags import BagError, TYPESTORE
from forklift_nav.bags.cdr import decode_joint_state, decode_pose
from forklift_nav.bags.replay import replay


@pytest.mark.parametrize('frame_length', range(9))
def test_the_fast_decoders_read_what_rclpy_writes(frame_length: int) -> None:
    frame = 'f' * frame_length            # every alignment after the header's string
    pose = PoseStamped()
    pose.header.frame_id, pose.header.stamp.sec, pose.header.stamp.nanosec = frame, 17, 5
    pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = 1.25, -2.5, 0.125
    pose.pose.orientation.z, pose.pose.orientation.w = 0.6, 0.8
    data = bytes(serialize_message(pose))
    assert decode_pose(data) == (17 * 10**9 + 5, frame, (1.25, -2.5, 0.125, 0.0, 0.0, 0.6, 0.8))
    assert decode_pose(data) == decode_pose(TYPESTORE.serialize_cdr(   # big-endian path too
        TYPESTORE.deserialize_cdr(data, 'geometry_msgs/msg/PoseStamped'),
        'geometry_msgs/msg/PoseStamped', little_endian=False))
    for names in ([], ['s'], ['steering_joint', 'traction_joint'], ['ab', 'abc', 'abcde']):
        for positions in ([], [0.5 + k for k in range(len(names))]):
            joints = JointState()
            joints.header.frame_id, joints.header.stamp.sec = frame, 3
            joints.name = names
            joints.position = positions
            joints.velocity = [math.nan] + [2.0] * (len(names) - 1) if names else []
            joints.effort = [1.0] * len(names)
            expected = deserialize_message(bytes(serialize_message(joints)), JointState)
            stamp, got_names, got_positions, got_velocities = decode_joint_state(
                bytes(serialize_message(joints)))
            assert stamp == 3 * 10**9 and got_names == list(expected.name)
            assert list(got_positions) == list(expected.position)
            assert [repr(v) for v in got_velocities] == [repr(v) for v in expected.velocity]


def test_replay_keeps_the_poses_in_time_order(tmp_path: Path) -> None:
    drive_bag = write_drive_bag(tmp_path / 'drive', namespace=NAMESPACE)
    result = replay(drive_bag.bag)
    assert len(result.t) == len(drive_bag.poses)
    assert result.t == sorted(result.t)
    assert all(m for m in result.modes)


def test_library_errors_are_bag_errors(tmp_path: Path) -> None:
    with pytest.raises(BagError, match='no such bag'):
        replay(tmp_path / 'nothing')
