"""The pose the laws steer by: each NAV200 fix blended with the wheel odometry's motion.

Near the goal a raw fix is too coarse for the laws. They steer on alpha, the bearing of the
goal, and a fix's 5.8 mm per axis (Section 5.1's uniform 0.01 m) is 0.02 rad of bearing at
0.3 m, which the steering of (52) amplifies by k_v2 / (k_v1 rho). The laws then hand the
truck to the final approach (`core.dock_phases`) centimetres to the side of its axis, and
a truck that is off its axis must turn in place to face the goal point.

`PoseFilter` is a complementary filter. It moves its pose by the odometry's motion since the
last fix (`core.odometry`, as `core.controller` passes it), then pulls it a fraction GAIN of
the way to the new fix. The fixes' noise falls to sqrt(GAIN / (2 - GAIN)) of theirs: 0.38
at 0.25, 2.2 mm. The odometry's errors are forgotten within 1 / GAIN = 4 fixes (0.5 s): the
slip of Section 5.1 as the truck turns, which the wheels cannot see, and the drift of 1 % per
metre rolled. So the laws hand over closer to the goal's axis (docs/results.md, "Docking:
precision and speed"). Plain Python, no ROS.
"""
from __future__ import annotations

from forklift_nav.core.geometry import compose, Pose2D, wrap_angle

__all__ = ['GAIN', 'PoseFilter']

GAIN = 0.25


class PoseFilter:
    """`update` with every fix and the motion since the previous one; `reset` to start anew."""

    def __init__(self) -> None:
        self.pose: Pose2D | None = None

    def reset(self) -> None:
        """Forget the blend: the next fix is taken as it is."""
        self.pose = None

    def update(self, fix: Pose2D, motion: Pose2D) -> Pose2D:
        """The blended pose at this fix; `motion` is O_b's since the last, in its own frame."""
        if self.pose is None:
            self.pose = fix
            return fix
        moved = compose(self.pose, motion)
        self.pose = Pose2D(moved.x + GAIN * (fix.x - moved.x),
                           moved.y + GAIN * (fix.y - moved.y),
                           moved.theta + GAIN * wrap_angle(fix.theta - moved.theta))
        return self.pose
