"""The final approach's phases: measured moves that dock within the tolerances.

Within `final_radius` of the goal position the bearing to the goal, hence alpha and phi,
carries the position noise divided by rho (0.014 m / 0.1 m = 0.14 rad), and the laws, whose
steering gain on alpha' is k_v2 l, would turn it into steering noise. So the truck stands and
fuses fixes into a `core.pose_estimate.PoseEstimate` until the `GoalChecker` decides, then
moves in steps the wheel odometry measures, carrying the estimate by it:

- `Holding` (`holding`): stand and fuse, after the laws' drive or a straight move; then a move,
  a turn to the goal heading, `Settling`, or back to the laws if the truck is far off (Remark 4);
- `Aligning` (`aligning`): turn in place to face the goal point if it is to the side, or to the
  goal heading when the truck is on the goal's axis already; then, chained on, `Approaching`;
- `Approaching` (`approaching`): drive straight to abeam the goal point, then `Holding`;
- `Repositioning` (`repositioning`): where the goal point is beside the truck, first a straight
  leg along its axis, from whose end both turns in place are short
  (`core.dock_plan.via_leg`); then `Holding`, which measures anew and plans the approach;
- `TurningInPlace` (`turning in place`): turn to the goal heading (the rho = 0 case of
  Remarks 1 and 4; it does not move O_b), then `Settling`;
- `Settling` (`settling`): stand `settle_time`, then reached, or another move;
- `Entering` (`entering`): the pallet entry (`core.entry`). Once a stand or a turn confirms
  the truck on the goal's axis behind the staging pose, its lateral offset and heading within
  the staging tolerances, it drives forward along the axis, the wheel straight, onto the goal
  point, then holds. With the forks in, the moves are along the axis only: a truck off the
  goal's tolerances there backs out to the staging pose and enters again.

While it stands the wheel swings to where the next step needs it. Where the moves go is
`core.dock_plan`'s. Plain Python, no ROS.
"""
from __future__ import annotations

import math

from forklift_nav.core.control_laws import DriveCommand, turn_in_place
from forklift_nav.core.dock_plan import (
    entry_verdict,
    facing,
    facing_tolerance,
    inside_along_goal,
    move_in_pallet,
    plan_move,
    straight_on,
    via_leg,
)
from forklift_nav.core.geometry import Pose2D, relative, wrap_angle
from forklift_nav.core.goal_checker import GoalVerdict
from forklift_nav.core.limits import braking_speed
from forklift_nav.core.modes import Mode
from forklift_nav.core.navigation import FORWARD, navigation_variables
from forklift_nav.core.phase import Phase, PhaseContext, PoseSample, Step

__all__ = ['Aligning', 'Approaching', 'Entering', 'Holding', 'Repositioning', 'Settling',
           'TurningInPlace']

# The drive ends within DONE of the point. O_b stands when it moved less than STILL over the
# last period. The wheel rolls only once its steering command has stood STEER_SETTLE periods
# at the angle of the move: the PLC's PD follows with a lag, and a wheel not yet across (or
# not yet straight) moves O_b on a curve, where it slips.
DONE = 5e-4                  # [m]
STILL = 5e-4                 # [m]
STEER_SETTLE = 1
LAW_MODES = (Mode.STARTING, Mode.FORWARD, Mode.BACKWARD, Mode.ESCAPING)


class _Docking(Phase):
    """A phase of the final approach: each sample's fix first carries and feeds the estimate."""

    def step(self, ctx: PhaseContext, sample: PoseSample) -> Step:
        """Take the sample's fix (once, however many phases step it), then act."""
        if ctx.fused is not sample:
            ctx.fused = sample
            ctx.estimate.carry(sample.motion)
            moved = math.hypot(sample.motion.x, sample.motion.y)
            ctx.stood = moved < STILL
            if ctx.stood:                      # standing or turning in place
                ctx.estimate.fuse(sample.fix)
                ctx.stand_fixes += 1
                self.fused()
            else:                              # moving: the fix is as far off as its stamp
                speed = moved / ctx.config.gains.period
                ctx.estimate.fuse(sample.fix, speed * ctx.config.stamp_jitter)
        return self.act(ctx)

    def fused(self) -> None:
        """A fix was fused in this phase."""

    def act(self, ctx: PhaseContext) -> Step:
        """This sample's command and the next mode."""
        raise NotImplementedError


class _Stand(_Docking):
    """Stand and measure; `decide` once the fixes allow a look."""

    def __init__(self) -> None:
        self.fixes = 0           # fused in this stand

    def fused(self) -> None:
        """Count it."""
        self.fixes += 1

    def act(self, ctx: PhaseContext) -> Step:
        """A decision, or zero speed with the wheel set for the next move."""
        if ctx.estimate.pose is not None and self._looks(ctx):
            decided = self._decide(ctx)
            if decided is not None:
                return decided
        return Step(_stand_still(ctx), self.mode)

    def _least(self, ctx: PhaseContext) -> int:
        return ctx.config.hold_samples

    def _looks(self, ctx: PhaseContext) -> bool:
        """Whether the stand decides now: first look, each doubling of the fixes, last call.

        The first look in this phase, then each time the fixes since O_b moved double: a few
        looks, each a test at the bounds' 1e-4 (`core.pose_estimate`).
        """
        cfg, n, least = ctx.config, ctx.stand_fixes, self._least(ctx)
        if self.fixes < least:
            return False
        doubling = n % cfg.hold_samples == 0 and (k := n // cfg.hold_samples) & (k - 1) == 0
        return self.fixes == least or doubling or n >= ctx.goal_checker.max_fixes

    def _decide(self, ctx: PhaseContext) -> Step | None:
        """Reached, a turn, a move, the laws again, or (None) more fixes first.

        While the position is undecided, a heading clearly off is turned already: a turn in
        place does not move O_b, and its fixes count for the position too.
        """
        cfg, estimate, goal = ctx.config, ctx.estimate, ctx.docking_goal
        held, last_call = ctx.estimated_pose, ctx.stand_fixes >= ctx.goal_checker.max_fixes
        if ctx.staging:
            ready = entry_verdict(ctx, last_call)
            if ready is not GoalVerdict.OUTSIDE:
                return None if ready is GoalVerdict.UNDECIDED else Step(None, Mode.ENTERING)
        nav = navigation_variables(held, goal)
        far = nav.rho > 1.5 * max(cfg.final_radius, cfg.xy_tolerance)
        if far and not (ctx.forced or ctx.on_line):
            return Step(_stand_still(ctx), Mode.STARTING)                      # Remark 4
        position = ctx.goal_checker.position(nav.rho, estimate.bound_xy, last_call)
        heading = ctx.goal_checker.heading(abs(wrap_angle(goal.theta - held.theta)),
                                           estimate.bound_theta, last_call)
        if ctx.entered and GoalVerdict.OUTSIDE in (position, heading):
            return Step(None, move_in_pallet(ctx, held, heading))
        if position is GoalVerdict.OUTSIDE:
            return Step(None, plan_move(ctx, held, nav))
        if heading is GoalVerdict.INSIDE and position is GoalVerdict.INSIDE:
            return Step(_stand_still(ctx), self._inside())
        if heading is GoalVerdict.OUTSIDE:
            return Step(None, Mode.TURNING)
        return None

    def _inside(self) -> Mode:
        raise NotImplementedError


class Holding(_Stand):
    """`holding`: after the laws' drive (a new estimate) or a straight move (the same one)."""

    mode = Mode.HOLDING

    def enter(self, ctx: PhaseContext, sample: PoseSample | None, came_from: Mode) -> None:
        """A stand where O_b has just moved: its fixes count anew."""
        if came_from in LAW_MODES:
            ctx.estimate.reset()
        ctx.stand_fixes = self.fixes = 0

    def _inside(self) -> Mode:
        return Mode.SETTLING


class Settling(_Stand):
    """`settling`: both tolerances held for `settle_time` standing, then reached."""

    mode = Mode.SETTLING

    def enter(self, ctx: PhaseContext, sample: PoseSample | None, came_from: Mode) -> None:
        """The fixes since O_b last moved keep counting (a turn does not move it)."""
        self.fixes = 0

    def _least(self, ctx: PhaseContext) -> int:
        cfg = ctx.config
        return max(cfg.hold_samples, round(cfg.settle_time / cfg.gains.period))

    def _inside(self) -> Mode:
        return Mode.REACHED


class _InPlace(_Docking):
    """A turn in place, closed loop on the estimate's heading."""

    def _turn(self, ctx: PhaseContext, target: float) -> DriveCommand:
        cfg = ctx.config
        error = wrap_angle(target - ctx.estimated_pose.theta)
        # The wheel rolls l |error| on its circle: it brakes in time as on a straight drive.
        roll = cfg.wheelbase * abs(error)
        k_theta = min(cfg.gains.k_theta, cfg.limits.turn_rate_max / abs(error),
                      braking_speed(roll, cfg.limits.a_max, cfg.gains.period) / roll)
        return _steer_first(ctx, turn_in_place(error, k_theta, cfg.wheelbase,
                                               ctx.command.delta))


class TurningInPlace(_InPlace):
    """`turning in place` to the goal heading, to within a quarter of the tolerance."""

    mode = Mode.TURNING

    def act(self, ctx: PhaseContext) -> Step:
        """Turn on; once there, settle."""
        goal_theta = ctx.docking_goal.theta
        if abs(wrap_angle(goal_theta - ctx.estimated_pose.theta)) <= (
                0.25 * ctx.goal_checker.yaw_tolerance):
            return Step(DriveCommand(0.0, ctx.command.delta), Mode.SETTLING)
        return Step(self._turn(ctx, goal_theta), self.mode)


class Aligning(_InPlace):
    """`aligning`: to face the goal point, or to the goal heading along the goal's axis.

    Facing the goal point, the target follows the estimate: the fixes fused while O_b stands
    in the turn sharpen the bearing the straight drive then takes. Along the goal's axis, the
    turn's fixes confirm the lateral offset or send the truck to face the point after all.
    Staging for a pallet entry behind the staging pose, the truck enters once the fixes of the
    turn, and of a stand after it while they are undecided, confirm the entry.
    """

    mode = Mode.ALIGNING

    def act(self, ctx: PhaseContext) -> Step:
        """Turn on; once there, drive (chained on: the odometry carries the estimate)."""
        plan = ctx.plan
        target = ctx.docking_goal.theta if plan.along_goal else facing(ctx)
        done = (0.25 * ctx.goal_checker.yaw_tolerance if plan.along_goal
                else facing_tolerance(ctx))
        if abs(wrap_angle(target - ctx.estimated_pose.theta)) > done:
            return Step(self._turn(ctx, target), self.mode)
        if plan.along_goal and ctx.staging:
            ready = entry_verdict(ctx, ctx.stand_fixes >= ctx.goal_checker.max_fixes)
            if ready is GoalVerdict.INSIDE:
                return Step(None, Mode.ENTERING)
            if ready is GoalVerdict.UNDECIDED:      # the wheel swings straight meanwhile
                return Step(DriveCommand(0.0, 0.0), self.mode)
        if plan.along_goal and not inside_along_goal(ctx):
            plan.along_goal = False
            return self.act(ctx)
        return Step(None, Mode.APPROACHING)


class Approaching(_Docking):
    """`approaching`: straight to abeam the goal point, closed loop on the carried estimate."""

    mode = Mode.APPROACHING

    def target(self, ctx: PhaseContext) -> Pose2D:
        """The point the drive ends abeam of."""
        return ctx.docking_goal

    def act(self, ctx: PhaseContext) -> Step:
        """Drive on, braking onto the point; there, hold."""
        target = self.target(ctx)
        remaining = relative(ctx.estimated_pose, Pose2D(target.x, target.y, 0.0)).x
        if abs(remaining) < DONE or remaining * ctx.plan.direction <= 0.0:
            return Step(DriveCommand(0.0, ctx.command.delta), Mode.HOLDING)
        speed = min(ctx.config.approach_speed,
                    braking_speed(abs(remaining), ctx.config.limits.a_max,
                                  ctx.config.gains.period))
        return Step(_steer_first(ctx, DriveCommand(math.copysign(speed, remaining), 0.0)),
                    self.mode)


class Repositioning(Approaching):
    """`repositioning`: the plan's leg along the truck's axis (`core.dock_plan.via_leg`)."""

    mode = Mode.REPOSITIONING

    def target(self, ctx: PhaseContext) -> Pose2D:
        """The leg's end."""
        if ctx.plan.via is None:
            raise RuntimeError('repositioning without a leg planned')
        return ctx.plan.via


class Entering(Approaching):
    """`entering`: the forks in, forward along the goal's axis onto the goal point."""

    mode = Mode.ENTERING

    def enter(self, ctx: PhaseContext, sample: PoseSample | None, came_from: Mode) -> None:
        """The goal itself is docked on now, with its own tolerances."""
        ctx.stage(False)
        ctx.entered = True
        ctx.plan.direction = FORWARD


def _stand_still(ctx: PhaseContext) -> DriveCommand:
    """Zero speed; once O_b stands, the wheel is set for the move that will follow.

    The wheel swings at `limits.delta_rate_max`, a second from straight to across. A wheel
    steered while O_b stands does not move it, so the swing runs while the fixes are taken:
    across for a turn in place (nearly every stand ends in one; on the side the wheel leans
    to, which `turn_in_place` then keeps), straight where the goal point lies on the truck's
    axis and the next move is a drive.
    """
    delta = ctx.command.delta
    if ctx.command.v != 0.0 or not ctx.stood or ctx.estimate.pose is None:
        return DriveCommand(0.0, delta)
    if straight_on(ctx) or via_leg(ctx, ctx.estimate.pose) is not None:
        ready = 0.0
    else:
        lean = delta if delta != 0.0 else -wrap_angle(ctx.docking_goal.theta
                                                      - ctx.estimate.pose.theta)
        ready = math.copysign(0.5 * math.pi, lean)
    if ready != delta:
        ctx.steered = 0          # the wheel follows the command with a lag (STEER_SETTLE)
    return DriveCommand(0.0, ready)


def _steer_first(ctx: PhaseContext, wanted: DriveCommand) -> DriveCommand:
    """`wanted` once the wheel stands at its angle (STEER_SETTLE); until then, steer only.

    A wheel still rolling stops first: steered as it rolls, it would move O_b on a curve.
    """
    if abs(wanted.delta - ctx.command.delta) > 0.01:
        ctx.steered = 0
        if ctx.command.v != 0.0:
            return DriveCommand(0.0, ctx.command.delta)
    else:
        ctx.steered += 1
    if ctx.steered < STEER_SETTLE:
        return DriveCommand(0.0, wanted.delta)
    return wanted
