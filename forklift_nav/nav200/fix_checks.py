"""`FixChecks`: what the driver checks in a decoded fix before publishing it; plain Python.

Three checks, in this order, against the last published fix:

- a *repeat*: the same x, y, heading, quality and reflector count within one scan period of
  the last published fix is the device answering again with the fix it already gave (the
  scan head gives one fix per revolution, about 8 Hz: docs/nav200-protocol.md section 8;
  Player's sicknav200.cc calls the "nominal nav update" 135 ms). It is not a new fix and is
  not published. The same values after a full revolution are a new measurement that came
  out equal (a standing truck) and are published;
- *outside the workspace*: O_b outside the rectangle where the truck can be;
- a *jump*: further from the last published fix than the truck can move in the time between
  the two (`v_max * dt + jump_margin`, and `v_max / wheelbase * dt + heading_margin` in
  heading: the tricycle turns fastest with its drive wheel across, omega = v / l). Since dt
  grows while fixes are refused, a fix is never refused for ever; the controller's check
  against the wheel odometry (`core.pose_check`) is the layer that keeps a wrong fix out.
"""
from __future__ import annotations

from dataclasses import dataclass
import math

from forklift_nav.core.geometry import Pose2D, wrap_angle
from forklift_nav.nav200.codec import Position

REPEAT, OUTSIDE, JUMP = 'repeat', 'outside_workspace', 'jump'


@dataclass(frozen=True)
class FixLimits:
    """Where the truck can be and how fast it can move (names as the driver's parameters)."""

    x_min: float                 # [m] fix_area.*
    x_max: float
    y_min: float
    y_max: float
    v_max: float                 # [m/s] limits.v_max
    yaw_rate_max: float          # [rad/s] v_max / wheelbase
    jump_margin: float           # [m] two fixes' noise and the speed's overshoot
    heading_margin: float        # [rad]
    scan_period: float           # [s] one fix per scan-head revolution


class FixChecks:
    """Judges each valid fix against the last published one; `accept` records a published fix.

    `last` is that fix: (the reply's position, O_b, the time it was published), or None.
    """

    def __init__(self) -> None:
        self.last: tuple[Position, Pose2D, float] | None = None

    def problem(self, position: Position, pose: Pose2D, now: float,
                limits: FixLimits) -> str | None:
        """REPEAT, OUTSIDE or JUMP for what is wrong with this fix of O_b at `now`, or None."""
        last = self.last
        if last is not None:
            last_position, _, last_time = last
            if position == last_position and now - last_time < limits.scan_period:
                return REPEAT
        if not (limits.x_min <= pose.x <= limits.x_max
                and limits.y_min <= pose.y <= limits.y_max):
            return OUTSIDE
        if last is not None:
            _, last_pose, last_time = last
            dt = max(0.0, now - last_time)
            distance = math.hypot(pose.x - last_pose.x, pose.y - last_pose.y)
            turned = abs(wrap_angle(pose.theta - last_pose.theta))
            if (distance > limits.v_max * dt + limits.jump_margin
                    or turned > limits.yaw_rate_max * dt + limits.heading_margin):
                return JUMP
        return None

    def accept(self, position: Position, pose: Pose2D, now: float) -> None:
        """This fix was published: the next ones are judged against it."""
        self.last = position, pose, now


def fix_variances(quality: int, stddev_xy: float, stddev_yaw: float,
                  mount: Pose2D) -> tuple[float, float]:
    """Variances (x and y [m^2], yaw [rad^2]) of a fix of O_b with `quality` (1..100).

    The standard deviations are those of a fix of quality 100 and grow as 100 / quality
    (quality 50: twice the noise). The head's heading noise moves O_b too, by the lever arm
    of the mount: |mount| * stddev_yaw, added in quadrature.
    """
    scale = 100.0 / max(1, quality)
    yaw = (stddev_yaw * scale) ** 2
    lever = math.hypot(mount.x, mount.y)
    return (stddev_xy * scale) ** 2 + lever ** 2 * yaw, yaw
