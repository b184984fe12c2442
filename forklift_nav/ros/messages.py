"""Messages to and from the core's plain types: poses and the drive `JointState` convention.

The convention itself (which joint, which field, NaN where unused) is
`forklift_nav.core.drive_joints`; this module only moves the arrays in and out of messages.
"""
from __future__ import annotations

import math

from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState

from forklift_nav.core.drive_joints import DriveJoints, DriveState
from forklift_nav.core.geometry import Pose2D, quaternion_to_yaw, yaw_to_quaternion
from forklift_nav.core.odometry import OdometrySample

# Covariances of `odom`: the wheel's speed is good to a few mm/s, its slip (Section 5.1) turns
# the velocity of O_b by up to 0.1 rad, i.e. 10 % of the speed across it.
SPEED_VARIANCE = 1e-4          # [(m/s)^2] along the truck
SLIP_FRACTION = 0.1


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


# Variance of the axes a planar fix does not measure (z, roll, pitch): large, "unknown", as
# robot_localization reads a 6x6 row-major (x, y, z, roll, pitch, yaw) covariance.
UNMEASURED_VARIANCE = 1e6


def pose_with_covariance_message(pose: Pose2D, frame_id: str, stamp: Time,
                                 variance_xy: float,
                                 variance_yaw: float) -> PoseWithCovarianceStamped:
    """A planar pose with x, y [m^2] and yaw [rad^2] variances, uncorrelated."""
    msg = PoseWithCovarianceStamped()
    stamped = pose_message(pose, frame_id, stamp)
    msg.header, msg.pose.pose = stamped.header, stamped.pose
    for i, variance in zip((0, 7, 14, 21, 28, 35),
                           (variance_xy, variance_xy, UNMEASURED_VARIANCE, UNMEASURED_VARIANCE,
                            UNMEASURED_VARIANCE, variance_yaw), strict=True):
        msg.pose.covariance[i] = variance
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


def odometry_message(sample: OdometrySample, wheelbase: float, stamp: Time,
                     frame_id: str = 'odom', child_frame_id: str = 'base_link') -> Odometry:
    """`odom` (REP-105): the dead-reckoned pose of O_b and its velocity in `base_link`."""
    msg = Odometry()
    msg.header.stamp = stamp
    msg.header.frame_id, msg.child_frame_id = frame_id, child_frame_id
    msg.pose.pose = pose_message(sample.pose, frame_id, stamp).pose
    speed = sample.v * math.cos(sample.delta)                                   # (16)-(17)
    msg.twist.twist.linear.x = speed
    msg.twist.twist.angular.z = -sample.v * math.sin(sample.delta) / wheelbase  # (18)
    across = (SLIP_FRACTION * speed) ** 2
    msg.twist.covariance[0], msg.twist.covariance[7] = SPEED_VARIANCE, across
    msg.twist.covariance[35] = SPEED_VARIANCE / wheelbase ** 2
    # Planar: z, roll and pitch are known to be 0; x, y and yaw drift without bound (no
    # absolute reference), so a fusing filter must not trust them over the NAV200's fixes.
    for i, variance in zip((0, 7, 14, 21, 28, 35), (1e3, 1e3, 1e-9, 1e-9, 1e-9, 1e3),
                           strict=True):
        msg.pose.covariance[i] = variance
    return msg
