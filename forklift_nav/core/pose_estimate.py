"""The truck's pose in the final approach: its fixes averaged, its moves carried by the wheels.

Near the goal one NAV200 fix is too coarse to dock on: uniform within 0.01 m (Section 5.1)
is a sigma of 5.8 mm per axis, more than a 5 mm tolerance. `PoseEstimate` fuses every fix of
the final approach into a mean whose sigma falls as 1/sqrt(n), and carries that mean through
its moves by the wheel odometry (`core.odometry`), which costs a drift per metre rolled and per
radian turned. A fix taken while O_b moves is off by the speed times its stamp's jitter
against the wheels (`pose_check.stamp_jitter`), and counts with that much more sigma: so the
estimate is ready when the truck stops.

The odometry's drift and the fixes' timing are the pose check's model (`core.pose_check`:
`pose_check.wheel_slip`, `heading_slip`, `stamp_jitter`), one set of numbers for both filters.
They stay two filters: the check judges each fix against an estimate that has not seen it
(held back `LAG` fixes) and fuses none while a fault lasts, where the docking estimate must
take each fix at once; and the controller docks in the Monte Carlo without a supervisor.
`bound_xy` and `bound_theta` say how far the mean may be from the truth: a 2-D position error
past `Z_XY` sigma, or a heading error past `Z_THETA` sigma, has a probability of 1e-4 (a stand
looks at its estimate a few times before it decides, and 200 runs must all end inside).
`core.controller` moves, or reports `reached`, only once these bounds allow it, so the number
of fixes follows the tolerance and the sensor's noise (`fixes_needed`).

One Kalman filter per axis, the two position axes with one variance. Plain Python, no ROS.
"""
from __future__ import annotations

import math

from forklift_nav.core.geometry import compose, Pose2D, wrap_angle

Z_XY = math.sqrt(2.0 * math.log(1e4))      # 4.29: P(|2-D normal| > Z_XY sigma) = 1e-4
Z_THETA = 3.89                             # P(|normal| > Z_THETA sigma) = 1e-4
# 1-sigma error of O_b's position per radian turned in place: the scrub of the wheel across
# moves O_b a little (the pose check, which never docks, has no need of it).
SCRUB_PER_RADIAN = 0.0005    # [m/rad]
# The bound a decision needs is a third of the tolerance: then an estimate within
# tolerance - bound is inside, and one further than 2 bounds is outside by more than a move
# would leave (core.controller).
SHARE = 1.0 / 3.0


def fixes_needed(tolerance: float, sigma: float, z: float) -> int:
    """Fresh fixes whose mean is within SHARE * tolerance of the truth (z sigma)."""
    return max(1, math.ceil((z * sigma / (SHARE * tolerance)) ** 2))


def supported_tolerance(fixes: int, sigma: float, z: float) -> float:
    """The smallest tolerance that `fixes` fresh fixes support (inverse of `fixes_needed`)."""
    return z * sigma / (SHARE * math.sqrt(fixes))


class PoseEstimate:
    """`fuse` the fixes of a standing O_b, `carry` the estimate by the odometry of each move."""

    def __init__(self, sigma_xy: float, sigma_theta: float, wheel_slip: float,
                 heading_slip: float) -> None:
        self.sigma_xy = sigma_xy
        self.sigma_theta = sigma_theta
        self.wheel_slip = wheel_slip          # [m/m, rad/m] per metre rolled, 1 sigma
        self.heading_slip = heading_slip      # [rad/rad] per radian turned, 1 sigma
        self.reset()

    def reset(self) -> None:
        """Forget everything: the next fix starts anew."""
        self.pose: Pose2D | None = None
        self.fixes = 0
        self._var_xy = self._var_theta = math.inf      # at the last fix fused
        self._rolled = self._turned = 0.0              # odometry since then

    @property
    def var_xy(self) -> float:
        """Variance per position axis [m^2]: the fused fixes', then the drift of the moves."""
        return (self._var_xy + (self.wheel_slip * self._rolled) ** 2
                + (SCRUB_PER_RADIAN * self._turned) ** 2)

    @property
    def var_theta(self) -> float:
        """Variance of the heading [rad^2]."""
        return (self._var_theta + (self.wheel_slip * self._rolled) ** 2
                + (self.heading_slip * self._turned) ** 2)

    @property
    def bound_xy(self) -> float:
        """[m] the position error the estimate is within (Z_XY sigma; inf before a fix)."""
        return Z_XY * math.sqrt(self.var_xy)

    @property
    def bound_theta(self) -> float:
        """[rad] the heading error the estimate is within (Z_THETA sigma)."""
        return Z_THETA * math.sqrt(self.var_theta)

    def carry(self, motion: Pose2D) -> None:
        """The truck moved by `motion` (in its own frame, from the odometry): so does the mean."""
        if self.pose is None:
            return
        self.pose = compose(self.pose, motion)
        self._rolled += math.hypot(motion.x, motion.y)
        self._turned += abs(motion.theta)

    def fuse(self, fix: Pose2D, blur: float = 0.0) -> None:
        """One fix; `blur` [m], the sigma its timing adds (moving: speed x stamp jitter)."""
        self.fixes += 1
        r_xy, r_theta = self.sigma_xy ** 2 + blur ** 2, self.sigma_theta ** 2
        if self.pose is None:
            self.pose, self._var_xy, self._var_theta = fix, r_xy, r_theta
        else:
            var_xy, var_theta = self.var_xy, self.var_theta
            k_xy, k_theta = var_xy / (var_xy + r_xy), var_theta / (var_theta + r_theta)
            p = self.pose
            self.pose = Pose2D(p.x + k_xy * (fix.x - p.x), p.y + k_xy * (fix.y - p.y),
                               p.theta + k_theta * wrap_angle(fix.theta - p.theta))
            self._var_xy, self._var_theta = k_xy * r_xy, k_theta * r_theta
        self._rolled = self._turned = 0.0
