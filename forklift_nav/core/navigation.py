"""Navigation variables (34)-(36) and the goal regions (37)-(38) of Section 2.4."""
from __future__ import annotations

import math
from typing import NamedTuple

from forklift_nav.core.geometry import Pose2D, wrap_angle

FORWARD = 1
BACKWARD = -1


class NavigationVariables(NamedTuple):
    """rho [m], alpha and phi [rad] of (34)-(36), and the heading error theta~ = alpha + phi."""

    rho: float
    alpha: float
    phi: float
    heading_error: float


def navigation_variables(pose: Pose2D, goal: Pose2D) -> NavigationVariables:
    """(34)-(36): distance to the goal and the two split angles, wrapped to [-pi, pi).

    At rho = 0 the bearing is undefined; atan2(0, 0) = 0 is returned and the caller must not
    use alpha or phi there (Remark 1).
    """
    dx, dy = goal.x - pose.x, goal.y - pose.y
    bearing = math.atan2(dy, dx)
    return NavigationVariables(
        rho=math.hypot(dx, dy),                                   # (34)
        alpha=wrap_angle(bearing - pose.theta),                   # (35)
        phi=wrap_angle(goal.theta - bearing),                     # (36)
        heading_error=wrap_angle(goal.theta - pose.theta))


def goal_region(alpha: float) -> int:
    """(37)-(38): FORWARD if the goal lies in Omega_front (|alpha| < pi/2), else BACKWARD.

    The boundary |alpha| = pi/2 belongs to neither set in the paper; it is taken as forward.
    """
    return FORWARD if abs(alpha) <= 0.5 * math.pi else BACKWARD


def virtual_angles(alpha: float, phi: float, direction: int) -> tuple[float, float]:
    """(alpha, phi) seen by the robot whose front is the direction of travel.

    Backward motion is the forward problem of a virtual truck turned by pi: the target
    (0, pi, pi) of Corollaries 1-2 becomes (0, 0, 0) in (alpha - pi, phi - pi).
    """
    if direction == FORWARD:
        return alpha, phi
    return wrap_angle(alpha - math.pi), wrap_angle(phi - math.pi)
