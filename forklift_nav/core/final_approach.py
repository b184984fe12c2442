"""The final approach of `core.controller.ConfigurationController`: measured moves to dock.

Within `final_radius` of the goal position the bearing to the goal, hence alpha and phi,
carries the position noise divided by rho (0.014 m / 0.1 m = 0.14 rad), and the laws, whose
steering gain on alpha' is k_v2 l, would turn it into steering noise. So the truck stands and
fuses fixes into a `core.pose_estimate.PoseEstimate` until its bound decides (`_decide`), then
moves in steps the wheel odometry measures: a turn in place to face the goal point if it is
to the side, a straight drive to it (chained on without a stop: the odometry carries the
estimate), a stand, and a turn in place to the goal heading (the rho = 0 case of Remarks 1
and 4; it does not move O_b). While it stands, the wheel swings to where the next step needs
it (`_stand_still`). `FinalApproach` holds these steps; the controller mixes it in. Plain
Python, no ROS.
"""
from __future__ import annotations

import math

from forklift_nav.core.control_laws import DriveCommand, turn_in_place
from forklift_nav.core.controller_config import ControllerConfig
from forklift_nav.core.geometry import Pose2D, relative, wrap_angle
from forklift_nav.core.modes import Mode
from forklift_nav.core.navigation import FORWARD, navigation_variables, NavigationVariables
from forklift_nav.core.pose_estimate import DRIFT_PER_METRE, PoseEstimate, Z_XY

# The final approach drives straight to the goal point when it is within ON_AXIS of the
# tolerance from the truck's axis, else first turns in place to face it, until the drive would
# pass the point within AIM of the tolerance: an arc would turn the truck as it rolls, and the
# slip of Section 5.1 (0.1 rad whenever it turns) would put O_b centimetres off what the wheels
# measure. ON_AXIS is half the tolerance, and leaves the other half to the bound of the
# estimate that decides after the drive: a narrower band sends more trucks into the turn to
# face the point, a second and more each. A turn aims to a quarter, so that a tight
# tolerance is confirmed in few fixes. The drive ends within DONE of the point. O_b stands
# when it moved less than STILL over the last period. The wheel rolls only once its steering
# command has stood STEER_SETTLE periods at the angle of the move: the PLC's PD follows with a
# lag, and a wheel not yet across (or not yet straight) moves O_b on a curve, where it slips.
ON_AXIS = 0.5                # of xy_tolerance
AIM = 0.25                   # of xy_tolerance
# A drive along the goal's axis is taken when it ends within AXIS_SHARE of the tolerance by
# the estimate: the rest is left for what averaging cannot see, a bias of the fixes (a
# reflector map surveyed 1 cm off; the `bias` noise reading of `sim.plant.PoseNoise`).
AXIS_SHARE = 0.5
FACING = 0.02                # [rad] at most: the turn's speed there, k_theta l FACING, is low
DONE = 5e-4                  # [m]
STILL = 5e-4                 # [m]
STEER_SETTLE = 1


class FinalApproach:
    """The final approach's steps, on the state of the `ConfigurationController` they serve."""

    # The host's state these steps read; ConfigurationController.__init__ makes it.
    config: ControllerConfig
    goal: Pose2D | None
    mode: Mode
    command: DriveCommand
    _estimate: PoseEstimate
    _forced: bool
    _direction_pending: bool
    _stand_fixes: int
    _fixes_here: int
    _steered: int
    _target: float
    _approach_direction: int
    _along_goal: bool

    @property
    def _goal(self) -> Pose2D:
        """The goal docked on: `step` runs the final approach only while one is set."""
        if self.goal is None:
            raise RuntimeError('final approach without a goal')
        return self.goal

    @property
    def _estimated_pose(self) -> Pose2D:
        """The estimate's pose, for the steps that run only once a stand has fused a fix."""
        if self._estimate.pose is None:
            raise RuntimeError('final approach step without a pose estimate')
        return self._estimate.pose

    def _hold(self) -> None:
        """Stop and measure anew: the laws' drive ended, or a truck far off came back."""
        self._estimate.reset()
        self._stand(Mode.HOLDING)

    def _stand(self, mode: Mode) -> None:
        """Stand and measure, after a move of O_b (HOLDING) or a turn in place (SETTLING).

        The fixes since O_b last moved (`_stand_fixes`) all measure the same position: a
        turn in place does not restart that count, only the count in this mode (`_fixes_here`).
        """
        if mode is Mode.HOLDING:
            self._stand_fixes = 0
        self.mode, self._fixes_here = mode, 0

    def _final_approach(self, pose: Pose2D, motion: Pose2D) -> DriveCommand:
        """One step of holding, aligning, approaching, turning or settling."""
        self._estimate.carry(motion)
        stood = math.hypot(motion.x, motion.y) < STILL     # O_b stood: standing or turning
        if stood:
            self._estimate.fuse(pose)
            self._stand_fixes += 1
            self._fixes_here += 1
        if self.mode in (Mode.HOLDING, Mode.SETTLING):
            self._decide()
        if self.mode in (Mode.ALIGNING, Mode.TURNING):
            return self._turn()
        if self.mode is Mode.APPROACHING:
            return self._approach()
        return self._stand_still(stood)

    def _stand_still(self, stood: bool) -> DriveCommand:
        """Zero speed; once O_b stands, the wheel is set for the move that will follow.

        The wheel swings at `limits.delta_rate_max`, a second from straight to across. A
        wheel steered while O_b stands does not move it, so the swing runs while the fixes are
        taken: across for a turn in place (nearly every stand ends in one; on the side the
        wheel leans to, which `turn_in_place` then keeps), straight where the goal point lies
        on the truck's axis and the next move is a drive.
        """
        delta = self.command.delta
        if self.command.v != 0.0 or not stood or self._estimate.pose is None:
            return DriveCommand(0.0, delta)
        if self._straight_on():
            ready = 0.0
        else:
            lean = delta if delta != 0.0 else -wrap_angle(self._goal.theta
                                                          - self._estimate.pose.theta)
            ready = math.copysign(0.5 * math.pi, lean)
        if ready != delta:
            self._steered = 0       # the wheel follows the command with a lag (STEER_SETTLE)
        return DriveCommand(0.0, ready)

    def _straight_on(self) -> bool:
        """Whether the goal point lies on the estimate's axis, a drive away."""
        local = relative(self._estimated_pose, Pose2D(self._goal.x, self._goal.y, 0.0))
        return (abs(local.y) <= ON_AXIS * self.config.xy_tolerance
                and abs(local.x) > self.config.xy_tolerance)

    def _decide(self) -> None:
        """Standing: reached, a turn, a move, the laws again, or more fixes first.

        The estimate's bound b decides (`core.pose_estimate`): within the tolerance when
        error + b <= tolerance; outside by more than a move would leave when
        error (1 - Z drift) > 2 b, since the truth is then further than b from the goal and a
        move leaves it within b plus the move's drift. In between, more fixes decide; after
        `max_fixes` the bound is a third of the tolerance, where one of the two always holds.
        So no move is made that may leave the truck further from the goal than it was. While
        the position is undecided, a heading clearly off is turned already: a turn in place
        does not move O_b, and its fixes count for the position too.
        """
        cfg, estimate = self.config, self._estimate
        if estimate.pose is None or not self._looks():
            return
        held, last_call = estimate.pose, self._stand_fixes >= cfg.max_fixes
        nav = navigation_variables(held, self._goal)
        if not self._forced and nav.rho > 1.5 * max(cfg.final_radius,
                                                      cfg.xy_tolerance):     # Remark 4
            self._direction_pending = True
            self.mode = Mode.STARTING
            return
        bound = estimate.bound_xy
        inside = nav.rho + bound <= cfg.xy_tolerance
        if not inside and (last_call or nav.rho * (1.0 - Z_XY * DRIFT_PER_METRE) > 2.0 * bound):
            self._move(held, nav)
            return
        heading_error = abs(wrap_angle(self._goal.theta - held.theta))
        bound = estimate.bound_theta
        if heading_error + bound <= cfg.yaw_tolerance:
            if inside and self.mode is Mode.SETTLING:
                self.mode = Mode.REACHED
            elif inside:
                self._stand(Mode.SETTLING)
        elif last_call or heading_error > 2.0 * bound:
            self._turn_to(self._goal.theta, Mode.TURNING)

    def _looks(self) -> bool:
        """Whether a stand decides now: first look, each doubling of the fixes, last call.

        The first look in this mode, then each time the fixes since O_b moved double: a few
        looks, each a test at the bounds' 1e-4 (`core.pose_estimate`). The first comes
        after `hold_samples` fixes, or after `settle_time` when settling after a turn.
        """
        cfg, n = self.config, self._stand_fixes
        least = cfg.hold_samples if self.mode is Mode.HOLDING else max(
            cfg.hold_samples, round(cfg.settle_time / cfg.gains.period))
        if self._fixes_here < least:
            return False
        doubling = n % cfg.hold_samples == 0 and (k := n // cfg.hold_samples) & (k - 1) == 0
        return self._fixes_here == least or doubling or n >= cfg.max_fixes

    def _move(self, held: Pose2D, nav: NavigationVariables) -> None:
        """To the goal point: straight, after a turn in place to face it if it is to the side.

        The laws bring the truck near the goal's axis (docs/results.md gives how near): when
        it is within AXIS_SHARE of the tolerance of that
        axis, the truck turns to the goal heading first, and if the fixes of the turn confirm
        it, drives along the axis: the one turn in place it needs anyway is then the only
        one. Otherwise the turn goes on to face the goal point.
        """
        cfg = self.config
        local = relative(self._goal, held)         # the truck in the goal's frame
        self._along_goal = abs(local.y) <= AXIS_SHARE * cfg.xy_tolerance   # confirmed later
        if self._along_goal:
            self._approach_direction = FORWARD if local.x < 0.0 else -FORWARD
            self._turn_to(self._goal.theta, Mode.ALIGNING)
            return
        across = nav.rho * math.sin(nav.alpha)     # goal in the body frame of the estimate
        self._approach_direction = -FORWARD if abs(nav.alpha) > 0.5 * math.pi else FORWARD
        if abs(across) <= ON_AXIS * cfg.xy_tolerance:
            self.mode = Mode.APPROACHING
            return
        self._turn_to(self._facing(), Mode.ALIGNING)

    def _inside_along_goal(self) -> bool:
        """Whether a drive along the goal's axis ends within AXIS_SHARE of the tolerance."""
        lateral = relative(self._goal, self._estimated_pose).y
        return abs(lateral) + self._estimate.bound_xy <= AXIS_SHARE * self.config.xy_tolerance

    def _facing(self) -> float:
        """The heading that faces the goal point from the estimate (backs onto it backward)."""
        held = self._estimated_pose
        bearing = math.atan2(self._goal.y - held.y, self._goal.x - held.x)
        return wrap_angle(bearing + (math.pi if self._approach_direction != FORWARD else 0.0))

    def _facing_tolerance(self) -> float:
        """[rad] a heading off the goal point by this passes it within AIM of the tolerance."""
        held = self._estimated_pose
        rho = math.hypot(self._goal.x - held.x, self._goal.y - held.y)
        return min(FACING, AIM * self.config.xy_tolerance / max(rho, 1e-6))

    def _turn(self) -> DriveCommand:
        """Turn in place to `_target` (a heading), closed loop on the estimate's heading.

        Facing the goal point, the target follows the estimate: the fixes fused while O_b
        stands in the turn sharpen the bearing the straight drive then takes.
        """
        cfg = self.config
        final = self.mode is Mode.TURNING or self._along_goal     # to the goal heading
        if not final:
            self._target = self._facing()
        error = wrap_angle(self._target - self._estimated_pose.theta)
        done = 0.25 * cfg.yaw_tolerance if final else self._facing_tolerance()
        if abs(error) <= done:
            if self.mode is Mode.TURNING:
                self._stand(Mode.SETTLING)
                return DriveCommand(0.0, self.command.delta)
            if self._along_goal and not self._inside_along_goal():
                self._along_goal = False         # the turn's fixes say no: face the point
                return self._turn()
            self.mode = Mode.APPROACHING     # chains on: the odometry carries the estimate
            return self._approach()
        # The wheel rolls l |error| on its circle: it brakes in time as on a straight drive.
        k_theta = min(cfg.gains.k_theta, cfg.limits.turn_rate_max / abs(error),
                      self._braking_speed(cfg.wheelbase * abs(error))
                      / (cfg.wheelbase * abs(error)))
        return self._steer_first(turn_in_place(error, k_theta, cfg.wheelbase,
                                               self.command.delta))

    def _braking_speed(self, distance: float) -> float:
        """The largest wheel speed from which the truck stops within `distance` [m] of roll.

        Held for the coming period, then brought down by a_max T a period: v T + v^2 / (2 a_max)
        of roll in all, the staircase's v T / 2 covering the PLC's PD, half a period behind.
        (With 1.5 v T the last centimetres of every drive and turn crept, 0.3-0.5 s each; no
        drive overshoots so that it ends further from the goal, `test_controller`.)
        """
        cfg = self.config
        a, period = cfg.limits.a_max, cfg.gains.period
        return a * (math.sqrt(period ** 2 + 2.0 * distance / a) - period)

    def _steer_first(self, wanted: DriveCommand) -> DriveCommand:
        """`wanted` once the wheel stands at its angle (STEER_SETTLE); until then, steer only.

        A wheel still rolling stops first: steered as it rolls, it would move O_b on a curve.
        """
        if abs(wanted.delta - self.command.delta) > 0.01:
            self._steered = 0
            if self.command.v != 0.0:
                return DriveCommand(0.0, self.command.delta)
        else:
            self._steered += 1
        if self._steered < STEER_SETTLE:
            return DriveCommand(0.0, wanted.delta)
        return wanted

    def _approach(self) -> DriveCommand:
        """Drive straight to abeam the goal point, closed loop on the carried estimate."""
        cfg = self.config
        remaining = relative(self._estimated_pose, Pose2D(self._goal.x, self._goal.y, 0.0)).x
        if abs(remaining) < DONE or remaining * self._approach_direction <= 0.0:
            self._stand(Mode.HOLDING)
            return DriveCommand(0.0, self.command.delta)
        speed = min(cfg.approach_speed, self._braking_speed(abs(remaining)))
        return self._steer_first(DriveCommand(math.copysign(speed, remaining), 0.0))

    def _turn_to(self, heading: float, mode: Mode) -> None:
        self.mode, self._target = mode, heading
