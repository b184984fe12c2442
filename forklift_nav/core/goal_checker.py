"""`GoalChecker`: is the goal reached, missed, or not known yet (Nav2's goal checker's role).

The final approach judges a standing truck by its pose estimate (`core.pose_estimate`) and
the estimate's bound b: within a tolerance when error + b <= tolerance; outside it by more
than a move would leave when error (1 - Z drift) > 2 b for the position (the truth is then
further than b from the goal, and a move leaves it within b plus the move's drift) and when
error > 2 b for the heading. In between, more fixes decide; at the last call (`max_fixes`)
the bound is a third of the tolerance, where one of the two always holds. So no move is made
that may leave the truck further from the goal than it was.
"""
from __future__ import annotations

import enum

from forklift_nav.core.pose_estimate import DRIFT_PER_METRE, Z_XY

__all__ = ['GoalChecker', 'GoalVerdict']


class GoalVerdict(enum.Enum):
    """What the estimate says of one tolerance."""

    INSIDE = 'inside'
    OUTSIDE = 'outside'
    UNDECIDED = 'undecided'


class GoalChecker:
    """The position and heading verdicts for a goal's tolerances [m], [rad]."""

    def __init__(self, xy_tolerance: float, yaw_tolerance: float) -> None:
        self.xy_tolerance = xy_tolerance
        self.yaw_tolerance = yaw_tolerance

    def position(self, error: float, bound: float, last_call: bool) -> GoalVerdict:
        """The distance to the goal point [m] with its bound [m]."""
        if error + bound <= self.xy_tolerance:
            return GoalVerdict.INSIDE
        if last_call or error * (1.0 - Z_XY * DRIFT_PER_METRE) > 2.0 * bound:
            return GoalVerdict.OUTSIDE
        return GoalVerdict.UNDECIDED

    def heading(self, error: float, bound: float, last_call: bool) -> GoalVerdict:
        """The heading error [rad] with its bound [rad]."""
        if error + bound <= self.yaw_tolerance:
            return GoalVerdict.INSIDE
        if last_call or error > 2.0 * bound:
            return GoalVerdict.OUTSIDE
        return GoalVerdict.UNDECIDED
