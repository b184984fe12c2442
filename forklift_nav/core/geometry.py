"""Planar pose helpers: angle wrapping and yaw <-> quaternion (REP-103, z up)."""
from __future__ import annotations

import math
from typing import NamedTuple

TWO_PI = 2.0 * math.pi


class Pose2D(NamedTuple):
    """A planar pose in metres and radians (x forward, y left, theta counter-clockwise)."""

    x: float
    y: float
    theta: float


def wrap_angle(angle: float) -> float:
    """Wrap an angle to [-pi, pi)."""
    return (angle + math.pi) % TWO_PI - math.pi


def yaw_to_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """Return the (x, y, z, w) quaternion of a rotation by `yaw` about z."""
    half = 0.5 * yaw
    return 0.0, 0.0, math.sin(half), math.cos(half)


def quaternion_to_yaw(x: float, y: float, z: float, w: float) -> float:
    """Return the rotation about z of a quaternion (the yaw of its ZYX Euler angles)."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def is_planar_unit_quaternion(x: float, y: float, z: float, w: float,
                              tolerance: float = 1e-3) -> bool:
    """Tell whether a quaternion has unit norm and rotates about z only."""
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    return abs(norm - 1.0) <= tolerance and math.hypot(x, y) <= tolerance


def relative(origin: Pose2D, pose: Pose2D) -> Pose2D:
    """`pose` in the frame of `origin` (origin^-1 * pose)."""
    dx, dy = pose.x - origin.x, pose.y - origin.y
    c, s = math.cos(origin.theta), math.sin(origin.theta)
    return Pose2D(c * dx + s * dy, -s * dx + c * dy, pose.theta - origin.theta)


def compose(origin: Pose2D, motion: Pose2D) -> Pose2D:
    """`motion` (in the frame of `origin`) applied to `origin` (origin * motion)."""
    c, s = math.cos(origin.theta), math.sin(origin.theta)
    return Pose2D(origin.x + c * motion.x - s * motion.y, origin.y + s * motion.x + c * motion.y,
                  origin.theta + motion.theta)
