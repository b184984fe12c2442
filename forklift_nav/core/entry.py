"""Pallet entry: the staging pose the truck docks at before the forks go in straight.

With `entry_length` L > 0 the forks (the truck's +x side, REP-103) must enter the pallet's
pockets straight. The truck first docks at the staging pose S, L behind the goal G on G's
axis and with G's heading (Nav2's docking server stages likewise, docs/baselines.md 2),
then drives the last stretch forward along the axis with the wheel straight
(`core.dock_phases.Entering`). Driving straight the heading does not change (the slip of
Section 5.1 acts only while the truck turns: `sim.plant.Body`), so at depth s into the entry
the lateral error is y_S + s sin(e_theta), largest at s = L. The staging tolerances keep it
within `AXIS_SHARE` of the xy tolerance by the estimate, the rest left for a bias of the fixes
as along the goal's axis (`core.goal_checker`): the heading within HEADING_SHARE of the yaw
tolerance, what a turn in place aims at, and the position within what is left,
AXIS_SHARE xy_tolerance - L yaw_S.
"""
from __future__ import annotations

import math

from forklift_nav.core.geometry import compose, Pose2D
from forklift_nav.core.goal_checker import AXIS_SHARE

__all__ = ['HEADING_SHARE', 'staging_pose', 'staging_tolerances']

HEADING_SHARE = 0.25         # of yaw_tolerance


def staging_pose(goal: Pose2D, entry_length: float) -> Pose2D:
    """S: `entry_length` behind `goal` on its axis, with its heading."""
    return compose(goal, Pose2D(-entry_length, 0.0, 0.0))


def staging_tolerances(xy_tolerance: float, yaw_tolerance: float,
                       entry_length: float) -> tuple[float, float]:
    """[m], [rad] at S: the entry then stays within AXIS_SHARE of `xy_tolerance` (module doc).

    Raises ValueError when the entry is too long for any lateral share to be left.
    """
    yaw = HEADING_SHARE * yaw_tolerance
    xy = AXIS_SHARE * xy_tolerance - entry_length * math.sin(yaw)
    if xy <= 0.0:
        longest = AXIS_SHARE * xy_tolerance / math.sin(yaw)
        raise ValueError(f'entry_length {entry_length:g} m leaves no lateral tolerance at the '
                         f'staging pose; at these tolerances it must be < {longest:.2f} m')
    return xy, yaw
