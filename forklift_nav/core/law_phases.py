"""The phases that drive by the laws: starting, the drive itself, the Remark 2 escape.

- `Starting`: a goal arrived (or the truck was pushed far off it, Remark 4); at the next pose
  the travel direction is chosen from the goal's side, (37)-(38), or, inside `final_radius`,
  the final approach starts at once.
- `LawDrive` (`forward`, `backward`): the nominal or robust law (`core.control_laws`) on the
  fix blended with the wheel odometry. The direction is kept; it flips only when |alpha| of
  the travel direction has been past pi/2 by `direction_hysteresis` for `direction_confirm`
  samples, so pose noise near |alpha| = pi/2 cannot make it chatter. The wheel is kept on its
  side near +-pi/2 (`keep_wheel_side`) and no faster than the truck stops within rho. Inside
  `final_radius`, or once the `ProgressChecker` finds the drive stuck, the final approach
  takes over (`core.dock_phases`).
- `Escaping`: a truck stalled at the alpha = +-pi/2 equilibrium, where both virtual inputs
  vanish (Remark 2), is pushed off it at `escape_speed` for `escape_time`.

`final_radius = 0` leaves the laws alone all the way, as the paper simulates them.
"""
from __future__ import annotations

import math

from forklift_nav.core.control_laws import configuration_law, DriveCommand, keep_wheel_side
from forklift_nav.core.limits import braking_speed
from forklift_nav.core.modes import Mode
from forklift_nav.core.navigation import FORWARD, NavigationVariables, virtual_angles
from forklift_nav.core.phase import Phase, PhaseContext, PoseSample, start_mode, Step

__all__ = ['STALL_SAMPLES', 'Escaping', 'LawDrive', 'Starting']

STALL_SAMPLES = 3    # samples at the Remark 2 equilibrium before the escape


class Starting(Phase):
    """The direction is chosen at the first pose after a goal (or after Remark 4)."""

    mode = Mode.STARTING

    def step(self, ctx: PhaseContext, sample: PoseSample) -> Step:
        """Hand over to the laws' drive or to the final approach, this sample."""
        return Step(None, start_mode(ctx, sample))


class LawDrive(Phase):
    """The laws (51)-(55) or (68)-(85), forward or backward."""

    def __init__(self) -> None:
        self.past_boundary = 0    # samples with |alpha_v| past pi/2 + hysteresis
        self.stalled = 0          # samples at the Remark 2 equilibrium
        self._mode = Mode.FORWARD

    @property
    def mode(self) -> Mode:  # type: ignore[override]
        """`forward` or `backward`, as the truck travels."""
        return self._mode

    def enter(self, ctx: PhaseContext, sample: PoseSample | None, came_from: Mode) -> None:
        """A drive starts (`Starting`, `Escaping`) in the direction `start_mode` chose."""
        self._mode = Mode.FORWARD if ctx.direction == FORWARD else Mode.BACKWARD
        self.past_boundary = self.stalled = 0
        if sample is not None:
            ctx.progress.reset(sample.nav.rho)

    def step(self, ctx: PhaseContext, sample: PoseSample) -> Step:
        """The law's command; the final approach inside `final_radius` or once stuck."""
        cfg, nav = ctx.config, sample.nav
        if ctx.progress.stuck(nav.rho, cfg.gains.period, cfg.progress_timeout):
            ctx.forced = True
        if nav.rho < cfg.final_radius or ctx.forced:
            return Step(None, Mode.HOLDING)
        self._keep_or_flip_direction(ctx, nav)
        wanted = configuration_law(nav.rho, nav.alpha, nav.phi, ctx.direction, cfg.gains,
                                   cfg.wheelbase, cfg.robust)
        if not cfg.laws_only:
            wanted = keep_wheel_side(wanted, ctx.command.delta)
            # No faster than the truck stops within rho: the final approach takes over inside
            # final_radius, and a truck still at speed there would brake past the goal.
            stop_within = braking_speed(nav.rho, cfg.limits.a_max, cfg.gains.period)
            if abs(wanted.v) > stop_within:
                wanted = DriveCommand(math.copysign(stop_within, wanted.v), wanted.delta)
        if self._stalled(ctx, nav, wanted):
            return Step(DriveCommand(ctx.direction * cfg.escape_speed, ctx.command.delta),
                        Mode.ESCAPING)
        return Step(wanted, self.mode)

    def _keep_or_flip_direction(self, ctx: PhaseContext, nav: NavigationVariables) -> None:
        alpha_v, _ = virtual_angles(nav.alpha, nav.phi, ctx.direction)
        if abs(alpha_v) > 0.5 * math.pi + ctx.config.direction_hysteresis:
            self.past_boundary += 1
        else:
            self.past_boundary = 0
        if self.past_boundary >= ctx.config.direction_confirm:
            ctx.direction = -ctx.direction
            self._mode = Mode.FORWARD if ctx.direction == FORWARD else Mode.BACKWARD
            ctx.direction_flips += 1
            self.past_boundary = 0

    def _stalled(self, ctx: PhaseContext, nav: NavigationVariables,
                 wanted: DriveCommand) -> bool:
        """Remark 2: at alpha = +-pi/2 with phi = +-1 both virtual inputs vanish."""
        cfg = ctx.config
        # |cos| of alpha and of the virtual alpha - pi are the same: either direction.
        stalled = (abs(wanted.v) < 0.5 * cfg.escape_speed and abs(math.cos(nav.alpha)) < 0.1
                   and nav.rho > cfg.xy_tolerance)
        self.stalled = self.stalled + 1 if stalled else 0
        if self.stalled < STALL_SAMPLES:
            return False
        self.stalled = 0
        return True


class Escaping(Phase):
    """Remark 2's push off the equilibrium, in the travel direction, the wheel as it is."""

    mode = Mode.ESCAPING

    def __init__(self) -> None:
        self.countdown = 0

    def enter(self, ctx: PhaseContext, sample: PoseSample | None, came_from: Mode) -> None:
        """The push lasts `escape_time`."""
        self.countdown = max(1, round(ctx.config.escape_time / ctx.config.gains.period))

    def step(self, ctx: PhaseContext, sample: PoseSample) -> Step:
        """Push on; after the last sample of it, start anew (the laws, or docking).

        The last push is already in the direction the laws take next (`start_mode` sets it).
        """
        self.countdown -= 1
        following = start_mode(ctx, sample) if self.countdown <= 0 else self.mode
        return Step(DriveCommand(ctx.direction * ctx.config.escape_speed, ctx.command.delta),
                    following)
