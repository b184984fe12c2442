"""The final approach's plan: where the next move goes, and whether a pallet entry may begin.

`core.dock_phases` asks these when a stand decides (`plan_move`, `move_in_pallet`,
`entry_verdict`), while it stands and sets the wheel for what follows (`straight_on`,
`via_leg`), and while a turn runs (`facing`, `facing_tolerance`, `inside_along_goal`). The
plan itself is `core.phase.Plan` in the `PhaseContext`. Plain Python, no ROS.
"""
from __future__ import annotations

import math

from forklift_nav.core.geometry import compose, Pose2D, relative, wrap_angle
from forklift_nav.core.goal_checker import AXIS_SHARE, GoalVerdict
from forklift_nav.core.limits import travel_time
from forklift_nav.core.modes import Mode
from forklift_nav.core.navigation import FORWARD, NavigationVariables
from forklift_nav.core.phase import PhaseContext

__all__ = ['AIM', 'FACING', 'ON_AXIS', 'entry_verdict', 'facing', 'facing_tolerance',
           'inside_along_goal', 'move_in_pallet', 'plan_move', 'straight_on', 'via_leg']

# The final approach drives straight to the goal point when it is within ON_AXIS of the
# tolerance from the truck's axis, else first turns in place to face it, until the drive would
# pass the point within AIM of the tolerance: an arc would turn the truck as it rolls, and the
# slip of Section 5.1 (0.1 rad whenever it turns) would put O_b centimetres off what the wheels
# measure. ON_AXIS is half the tolerance, and leaves the other half to the bound of the
# estimate that decides after the drive: a narrower band sends more trucks into the turn to
# face the point, a second and more each. A turn aims to a quarter, so that a tight
# tolerance is confirmed in few fixes.
ON_AXIS = 0.5                # of xy_tolerance
AIM = 0.25                   # of xy_tolerance
# A drive along the goal's axis is taken when it ends within AXIS_SHARE of the tolerance by
# the estimate (`core.goal_checker`).
FACING = 0.02                # [rad] at most: the turn's speed there, k_theta l FACING, is low


def entry_verdict(ctx: PhaseContext, last_call: bool) -> GoalVerdict:
    """Whether the estimate is ready for the entry: on the axis behind the staging pose.

    Its lateral offset from the goal's axis and its heading error within the staging
    tolerances (`core.entry`), and O_b no further in than the staging pose (within its
    tolerance): the forks are still outside the pallet.
    """
    checker, goal, held = ctx.goal_checker, ctx.entry_goal, ctx.estimated_pose
    local = relative(goal, held)                    # the truck in the goal's frame
    if local.x > checker.xy_tolerance - ctx.config.entry_length:
        return GoalVerdict.OUTSIDE
    lateral = checker.position(abs(local.y), ctx.estimate.bound_xy, last_call)
    heading = checker.heading(abs(wrap_angle(goal.theta - held.theta)),
                              ctx.estimate.bound_theta, last_call)
    if GoalVerdict.OUTSIDE in (lateral, heading):
        return GoalVerdict.OUTSIDE
    if GoalVerdict.UNDECIDED in (lateral, heading):
        return GoalVerdict.UNDECIDED
    return GoalVerdict.INSIDE


def move_in_pallet(ctx: PhaseContext, held: Pose2D, heading: GoalVerdict) -> Mode:
    """With the forks in: along the goal's axis only, or back out to the staging pose.

    A truck off the goal's axis by less than the tolerance, its heading not outside it,
    moves along the axis onto the goal point; else it backs out along its own axis to the
    staging pose (no turn in place with the forks in a pallet) and stages again.
    """
    local = relative(ctx.docking_goal, held)        # the truck in the goal's frame
    if heading is not GoalVerdict.OUTSIDE and (
            abs(local.y) + ctx.estimate.bound_xy <= ctx.goal_checker.xy_tolerance):
        ctx.plan.direction = FORWARD if local.x < 0.0 else -FORWARD
        return Mode.APPROACHING
    ctx.restage()
    ctx.plan.direction = -FORWARD
    return Mode.APPROACHING


def plan_move(ctx: PhaseContext, held: Pose2D, nav: NavigationVariables) -> Mode:
    """To the goal point: straight, after a turn in place to face it if it is to the side.

    The laws bring the truck near the goal's axis (docs/results.md gives how near): when it is
    within AXIS_SHARE of the tolerance of that axis, the truck turns to the goal heading first,
    and if the fixes of the turn confirm it, drives along the axis: the one turn in place it
    needs anyway is then the only one. Otherwise the turn goes on to face the goal point.
    """
    plan, tolerance = ctx.plan, ctx.goal_checker.xy_tolerance
    plan.via = None
    local = relative(ctx.docking_goal, held)       # the truck in the goal's frame
    plan.along_goal = abs(local.y) <= AXIS_SHARE * tolerance       # confirmed by the turn
    if plan.along_goal:
        plan.direction = FORWARD if local.x < 0.0 else -FORWARD
        return Mode.ALIGNING
    across = nav.rho * math.sin(nav.alpha)         # goal in the body frame of the estimate
    plan.direction = -FORWARD if abs(nav.alpha) > 0.5 * math.pi else FORWARD
    if abs(across) <= ON_AXIS * tolerance:
        return Mode.APPROACHING
    plan.via = via_leg(ctx, held)
    if plan.via is not None:
        plan.direction = FORWARD if relative(held, plan.via).x > 0.0 else -FORWARD
        return Mode.REPOSITIONING
    return Mode.ALIGNING


def via_leg(ctx: PhaseContext, held: Pose2D) -> Pose2D | None:
    """Where to drive first along the truck's axis, so that both turns in place are short.

    A goal point beside the truck costs two long turns in place: to face it, then to the goal
    heading. Driven first along its axis to where the point lies beta = sqrt(|y| / l) off it
    (y the point's offset from the axis), the truck turns by about beta twice: beta minimises
    the rolls of the leg and of both turns, 2 sqrt(|y| / (a beta)) + 2 sqrt(l beta / a) with
    tan(beta) ~ beta. The leg ends within `final_radius` of the point, and is taken when the
    time it costs (the leg, the stand after it, the longer drive; `limits.travel_time`) is
    below the turns' time it saves. The wheel's swings are the same either way. Staging for a
    pallet entry, no leg ends further in than the staging pose. None: no leg.
    """
    cfg, goal = ctx.config, ctx.docking_goal
    point = relative(held, Pose2D(goal.x, goal.y, 0.0))     # in the truck's frame
    x, y = point.x, abs(point.y)
    if math.hypot(x, y) <= ctx.goal_checker.xy_tolerance:  # no move to come
        return None
    reach = min(y / math.tan(math.sqrt(y / cfg.wheelbase)),
                math.sqrt(max(cfg.final_radius ** 2 - y ** 2, 0.0)))
    if reach - abs(x) <= ctx.goal_checker.xy_tolerance:     # facing it turns little already
        return None
    limits, error = cfg.limits, wrap_angle(goal.theta - held.theta)
    side = 1.0 if x >= 0.0 else -1.0          # the leg backs away from the point's side

    def turns(bearing: float) -> float:       # to face the point (either end), then to the goal
        facing = wrap_angle(bearing - math.pi) if abs(bearing) > 0.5 * math.pi else bearing
        return sum(travel_time(cfg.wheelbase * abs(a), limits.turn_rate_max * cfg.wheelbase,
                               limits.a_max) for a in (facing, error - facing))

    def drive(distance: float) -> float:
        return travel_time(distance, cfg.approach_speed, limits.a_max)

    end = compose(held, Pose2D(x - side * reach, 0.0, 0.0))
    if ctx.staging and (relative(ctx.entry_goal, end).x
                        > ctx.goal_checker.xy_tolerance - cfg.entry_length):
        return None                  # it would take the forks further in than the staging pose
    direct = turns(math.atan2(point.y, x)) + drive(math.hypot(x, y))
    leg = abs(x - side * reach)
    via = (drive(leg) + cfg.hold_samples * cfg.gains.period
           + turns(math.atan2(point.y, side * reach)) + drive(math.hypot(reach, y)))
    return end if via < direct else None


def straight_on(ctx: PhaseContext) -> bool:
    """Whether the goal point lies on the estimate's axis, a drive away.

    Staging for a pallet entry, the point is the goal's: the entry is the next drive.
    """
    goal = ctx.entry_goal if ctx.staging else ctx.docking_goal
    local = relative(ctx.estimated_pose, Pose2D(goal.x, goal.y, 0.0))
    tolerance = ctx.goal_checker.xy_tolerance
    return abs(local.y) <= ON_AXIS * tolerance and abs(local.x) > tolerance


def inside_along_goal(ctx: PhaseContext) -> bool:
    """Whether a drive along the goal's axis ends within AXIS_SHARE of the tolerance."""
    lateral = relative(ctx.docking_goal, ctx.estimated_pose).y
    return abs(lateral) + ctx.estimate.bound_xy <= AXIS_SHARE * ctx.goal_checker.xy_tolerance


def facing(ctx: PhaseContext) -> float:
    """The heading that faces the goal point from the estimate (backs onto it backward)."""
    held, goal = ctx.estimated_pose, ctx.docking_goal
    bearing = math.atan2(goal.y - held.y, goal.x - held.x)
    return wrap_angle(bearing + (math.pi if ctx.plan.direction != FORWARD else 0.0))


def facing_tolerance(ctx: PhaseContext) -> float:
    """[rad] a heading off the goal point by this passes it within AIM of the tolerance."""
    held, goal = ctx.estimated_pose, ctx.docking_goal
    rho = math.hypot(goal.x - held.x, goal.y - held.y)
    return min(FACING, AIM * ctx.goal_checker.xy_tolerance / max(rho, 1e-6))
