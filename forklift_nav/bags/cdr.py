"""The two message types read for every pose, decoded by hand from little-endian CDR.

Every ROS 2 RMW writes little-endian CDR; decoding `PoseStamped` and `JointState` here is three
times faster than the generic deserializer, and anything else goes through rosbags. CDR aligns
each value to its size, counted from after the 4-byte header.
"""
from __future__ import annotations

from collections.abc import Sequence
import struct

from rosbags.typesys.stores.ros2_jazzy import geometry_msgs__msg__PoseStamped as PoseStamped
from rosbags.typesys.stores.ros2_jazzy import sensor_msgs__msg__JointState as JointState

from forklift_nav.bags.reader import deserialize

POSE = 'geometry_msgs/msg/PoseStamped'


JOINT_STATE = 'sensor_msgs/msg/JointState'


CDR_LE = b'\x00\x01'


_U32 = struct.Struct('<I')


_STAMP = struct.Struct('<iI')


_POSE = struct.Struct('<7d')


def _aligned(pos: int, size: int) -> int:
    return pos + (-(pos - 4)) % size


def _header(data: bytes) -> tuple[int, str, int]:
    """(stamp [ns], frame_id, offset after it) of a message that starts with a Header."""
    sec, nanosec = _STAMP.unpack_from(data, 4)
    (size,) = _U32.unpack_from(data, 12)
    if size == 0 or len(data) < 16 + size:
        raise ValueError('string runs past the message')
    return sec * 10**9 + nanosec, data[16:15 + size].decode(), 16 + size


def decode_pose(data: bytes) -> tuple[int, str, tuple[float, ...]]:
    """(stamp [ns], frame_id, (x, y, z, qx, qy, qz, qw)) of a serialized PoseStamped."""
    if data[:2] != CDR_LE:
        msg = deserialize(data, POSE, PoseStamped)
        p, q = msg.pose.position, msg.pose.orientation
        stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
        return stamp, msg.header.frame_id, (p.x, p.y, p.z, q.x, q.y, q.z, q.w)
    stamp, frame_id, pos = _header(data)
    return stamp, frame_id, _POSE.unpack_from(data, _aligned(pos, 8))


def decode_joint_state(data: bytes) -> tuple[int, list[str], Sequence[float],
                                             Sequence[float]]:
    """(stamp [ns], names, positions, velocities) of a serialized JointState."""
    if data[:2] != CDR_LE:
        msg = deserialize(data, JOINT_STATE, JointState)
        stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
        return stamp, list(msg.name), msg.position.tolist(), msg.velocity.tolist()
    stamp, _frame_id, pos = _header(data)
    pos = _aligned(pos, 4)
    (count,) = _U32.unpack_from(data, pos)
    pos += 4
    names = []
    for _ in range(count):
        pos = _aligned(pos, 4)
        (size,) = _U32.unpack_from(data, pos)
        names.append(data[pos + 4:pos + 3 + size].decode())
        pos += 4 + size
    arrays = []
    for _ in range(2):                   # position, velocity (effort is not needed)
        pos = _aligned(pos, 4)
        (count,) = _U32.unpack_from(data, pos)
        pos = _aligned(pos + 4, 8) if count else pos + 4
        arrays.append(struct.unpack_from(f'<{count}d', data, pos))
        pos += 8 * count
    return stamp, names, arrays[0], arrays[1]


