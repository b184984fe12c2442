"""The scanner head's mounting offset: it sits at `mount` = (x, y, yaw) in the truck frame at O_b.

The NAV200 measures the pose of its scanner head; the controller wants O_b's. These are the
rigid-body transforms between the two, for poses and velocities.
"""
from __future__ import annotations

import math

from forklift_nav.core.geometry import Pose2D, wrap_angle


def scanner_pose(truck: Pose2D, mount: Pose2D) -> Pose2D:
    """The scanner head's pose in the layer frame, given the truck's O_b pose."""
    c, s = math.cos(truck.theta), math.sin(truck.theta)
    return Pose2D(truck.x + c * mount.x - s * mount.y, truck.y + s * mount.x + c * mount.y,
                  wrap_angle(truck.theta + mount.theta))


def truck_pose(scanner: Pose2D, mount: Pose2D) -> Pose2D:
    """The truck's O_b pose in the layer frame, given the scanner head's pose."""
    theta = wrap_angle(scanner.theta - mount.theta)
    c, s = math.cos(theta), math.sin(theta)
    return Pose2D(scanner.x - c * mount.x + s * mount.y, scanner.y - s * mount.x - c * mount.y,
                  theta)


def scanner_velocity(vx: float, vy: float, omega: float,
                     mount: Pose2D) -> tuple[float, float, float]:
    """Velocity of the scanner head in its own frame, from the truck's at O_b (truck frame).

    Rigid body: v_s = v_Ob + omega x r_mount, then rotated by -mount yaw. Returns
    (vx, vy, omega) in m/s and rad/s; the turn rate is the same for every point.
    """
    wx, wy = vx - omega * mount.y, vy + omega * mount.x
    c, s = math.cos(mount.theta), math.sin(mount.theta)
    return c * wx + s * wy, -s * wx + c * wy, omega


def rotate(vx: float, vy: float, angle: float) -> tuple[float, float]:
    """Rotate a planar vector by `angle` (e.g. scanner frame to layer frame)."""
    c, s = math.cos(angle), math.sin(angle)
    return c * vx - s * vy, s * vx + c * vy


