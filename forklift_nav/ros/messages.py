"""Messages to and from the core's plain types: poses and the drive `JointState` convention.

The convention itself (which joint, which field, NaN where unused) is
`forklift_nav.core.drive_joints`; this module only moves the arrays in and out of messages.
"""
from __future__ import annotations

from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped
from sensor_msgs.msg import JointState

from forklift_nav.core.drive_joints import DriveJoints, DriveState
from forklift_nav.core.geometry import Pose2D, quaternion_to_yaw, yaw_to_quaternion


def pose_message(pose: Pose2D, frame_id: str, stamp: Time) -> PoseStamped:
    """A planar pose as a PoseStamped (z = 0, rotation about z)."""
    msg = PoseStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.pose.position.x = pose.x
    msg.pose.position.y = pose.y
    q = msg.pose.orientation
    q.x, q.y, q.z, q.w = yaw_to_quaternion(pose.theta)
    return msg


def planar_pose(msg: PoseStamped) -> Pose2D:
    """The (x, y, yaw) of a PoseStamped, without checking that it is planar."""
    p, q = msg.pose.position, msg.pose.orientation
    return Pose2D(p.x, p.y, quaternion_to_yaw(q.x, q.y, q.z, q.w))


def drive_command_message(joints: DriveJoints, v: float, delta: float,
                          stamp: Time) -> JointState:
    """A `drive_command`: v [m/s] and delta [rad] under the drive-joint convention."""
    msg = JointState()
    msg.header.stamp = stamp
    msg.header.frame_id = 'base_link'
    msg.name, msg.position, msg.velocity = joints.command(v, delta)
    return msg


def read_drive_command(joints: DriveJoints, msg: JointState) -> tuple[float, float]:
    """(v [m/s], delta [rad]) of a `drive_command`, or `JointStateRefused`."""
    return joints.read_command(msg.name, msg.position, msg.velocity, msg.effort)


def drive_feedback_message(joints: DriveJoints, state: DriveState, stamp: Time) -> JointState:
    """A `drive_feedback` message of the measured drive state."""
    msg = JointState()
    msg.header.stamp = stamp
    msg.header.frame_id = 'base_link'
    msg.name, msg.position, msg.velocity = joints.feedback(state)
    return msg


def read_drive_feedback(joints: DriveJoints, msg: JointState) -> DriveState:
    """The `DriveState` of a `drive_feedback` message, or `JointStateRefused`."""
    return joints.read_feedback(msg.name, msg.position, msg.velocity, msg.effort)
