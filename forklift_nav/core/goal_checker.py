"""`GoalChecker`: is the goal reached, missed, or not known yet (Nav2's goal checker's role).

The final approach judges a standing truck by its pose estimate (`core.pose_estimate`) and
the estimate's bound b: within a tolerance when error + b <= tolerance; outside it by more
than a move would leave when error (1 - Z drift) > 2 b for the position (the truth is then
further than b from the goal, and a move leaves it within b plus the move's drift) and when
error > 2 b for the heading. In between, more fixes decide; at the last call (`max_fixes`)
the bound is a third of the tolerance, where one of the two always holds. So no move is made
that may leave the truck further from the goal than it was.

A checker also knows when a stand must decide (`max_fixes`: enough fixes for both tolerances).
AXIS_SHARE is the share of the position tolerance a drive along the goal's axis (or into a
pallet, `core.entry`) may use by the estimate: the rest is left for what averaging cannot
see, a bias of the fixes (a reflector map surveyed 1 cm off; the `bias` noise reading of
`sim.plant.PoseNoise`).
"""
from __future__ import annotations

import enum

from forklift_nav.core.pose_estimate import fixes_needed, Z_THETA, Z_XY

__all__ = ['AXIS_SHARE', 'GoalChecker', 'GoalVerdict']

AXIS_SHARE = 0.5


class GoalVerdict(enum.Enum):
    """What the estimate says of one tolerance."""

    INSIDE = 'inside'
    OUTSIDE = 'outside'
    UNDECIDED = 'undecided'


class GoalChecker:
    """The position and heading verdicts for a goal's tolerances [m], [rad].

    `sigma_xy`, `sigma_theta`: the fixes' noise, and `least` the fewest fixes of a stand,
    which give `max_fixes`; `wheel_slip` the odometry's drift per metre a move adds.
    """

    def __init__(self, xy_tolerance: float, yaw_tolerance: float, sigma_xy: float,
                 sigma_theta: float, least: int, wheel_slip: float) -> None:
        self.xy_tolerance = xy_tolerance
        self.yaw_tolerance = yaw_tolerance
        self.wheel_slip = wheel_slip
        self.max_fixes = max(least, fixes_needed(xy_tolerance, sigma_xy, Z_XY),
                             fixes_needed(yaw_tolerance, sigma_theta, Z_THETA))

    def position(self, error: float, bound: float, last_call: bool) -> GoalVerdict:
        """The distance to the goal point [m] with its bound [m]."""
        if error + bound <= self.xy_tolerance:
            return GoalVerdict.INSIDE
        if last_call or error * (1.0 - Z_XY * self.wheel_slip) > 2.0 * bound:
            return GoalVerdict.OUTSIDE
        return GoalVerdict.UNDECIDED

    def heading(self, error: float, bound: float, last_call: bool) -> GoalVerdict:
        """The heading error [rad] with its bound [rad]."""
        if error + bound <= self.yaw_tolerance:
            return GoalVerdict.INSIDE
        if last_call or error > 2.0 * bound:
            return GoalVerdict.OUTSIDE
        return GoalVerdict.UNDECIDED
