"""What every phase of `core.controller.ConfigurationController` shares, and its transitions.

A phase is one object per controller mode (`core.modes.Mode`; the laws' drive serves both
`forward` and `backward`). Once a sample its `step` returns a `Step`: the command, and the mode
for the next sample; or no command and the mode to hand over to at once, which then steps the
same sample. `enter` runs on every hand-over into a phase. What crosses phases is in
`PhaseContext`: the goal, the last command, the travel direction, the docking estimate and
its counts, the final approach's plan, and whether the truck is staging for a pallet entry
(`core.entry`: the pose docked on is then the staging pose, with its tolerances). The
controller's own calls (`set_goal`, `cancel`, `restart`) make the other transitions.
`TRANSITIONS` is the one table of them all; test/core/test_phases.py checks that the
controller keeps to it, that every entry is taken, and that the table below says the same
(a row with no "from" goes on the row above):

| from | to |
|---|---|
| idle | starting |
| starting | forward, backward, holding, idle |
| forward | backward, escaping, holding, starting, idle |
| backward | forward, escaping, holding, starting, idle |
| escaping | forward, backward, holding, starting, idle |
| holding | starting, aligning, approaching, repositioning, turning in place, settling, |
| | entering, idle |
| aligning | approaching, entering, starting, idle |
| approaching | holding, starting, idle |
| repositioning | holding, starting, idle |
| entering | holding, starting, idle |
| turning in place | settling, starting, idle |
| settling | starting, aligning, approaching, repositioning, turning in place, entering, |
| | reached, idle |
| reached | starting, idle |

A new goal (`starting`) and a cancel (`idle`) come from any phase. A fault stop is no phase:
the supervisor (`core.supervisor`) brakes while the phase stands, and `restart` goes on by
`starting` (a reached goal stays reached).
"""
from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import NamedTuple

from forklift_nav.core.control_laws import DriveCommand
from forklift_nav.core.controller_config import ControllerConfig
from forklift_nav.core.entry import staging_pose
from forklift_nav.core.geometry import Pose2D, relative, wrap_angle
from forklift_nav.core.goal_checker import GoalChecker
from forklift_nav.core.modes import Mode
from forklift_nav.core.navigation import FORWARD, goal_region, NavigationVariables
from forklift_nav.core.pose_estimate import PoseEstimate
from forklift_nav.core.progress_checker import ProgressChecker

__all__ = ['TRANSITIONS', 'Phase', 'PhaseContext', 'Plan', 'PoseSample', 'Step', 'start_mode']

LINE_REACH = 2.0      # [m] the longest straight drive that replaces the laws on the line
M = Mode
_COMMANDED = (M.STARTING, M.IDLE)     # set_goal, cancel (and restart: starting)
TRANSITIONS: dict[Mode, frozenset[Mode]] = {
    M.IDLE: frozenset({M.STARTING}),
    M.STARTING: frozenset({M.FORWARD, M.BACKWARD, M.HOLDING, M.IDLE}),
    M.FORWARD: frozenset({M.BACKWARD, M.ESCAPING, M.HOLDING, *_COMMANDED}),
    M.BACKWARD: frozenset({M.FORWARD, M.ESCAPING, M.HOLDING, *_COMMANDED}),
    M.ESCAPING: frozenset({M.FORWARD, M.BACKWARD, M.HOLDING, *_COMMANDED}),
    M.HOLDING: frozenset({M.ALIGNING, M.APPROACHING, M.REPOSITIONING, M.TURNING, M.SETTLING,
                          M.ENTERING, *_COMMANDED}),
    M.ALIGNING: frozenset({M.APPROACHING, M.ENTERING, *_COMMANDED}),
    M.APPROACHING: frozenset({M.HOLDING, *_COMMANDED}),
    M.REPOSITIONING: frozenset({M.HOLDING, *_COMMANDED}),
    M.ENTERING: frozenset({M.HOLDING, *_COMMANDED}),
    M.TURNING: frozenset({M.SETTLING, *_COMMANDED}),
    M.SETTLING: frozenset({M.ALIGNING, M.APPROACHING, M.REPOSITIONING, M.TURNING, M.ENTERING,
                           M.REACHED, *_COMMANDED}),
    M.REACHED: frozenset(_COMMANDED),
}


class PoseSample(NamedTuple):
    """One pose sample as the phases see it."""

    fix: Pose2D                  # the NAV200's fix, as measured
    nav: NavigationVariables     # (34)-(36) of what the laws steer by (`core.pose_filter`)
    motion: Pose2D               # how O_b moved since the last sample, in its frame then


class Step(NamedTuple):
    """A phase's answer: the sample's command and the next mode; no command: hand over now."""

    command: DriveCommand | None
    next: Mode


@dataclass
class Plan:
    """The final approach's next move, as the stand that decided it planned it."""

    direction: int = FORWARD     # of the straight drive onto the goal point
    along_goal: bool = False     # turn to the goal heading first, then drive along its axis
    via: Pose2D | None = None    # the end of a repositioning leg along the truck's axis


@dataclass
class PhaseContext:
    """The controller's state that crosses phases."""

    config: ControllerConfig
    goal: Pose2D | None = None
    command: DriveCommand = field(default_factory=lambda: DriveCommand(0.0, 0.0))
    direction: int = FORWARD
    direction_flips: int = 0
    forced: bool = False          # the progress checker gave the laws up for this goal
    on_line: bool = False         # the drive started on the goal's line: docked by moves
    progress: ProgressChecker = field(default_factory=ProgressChecker)
    estimate: PoseEstimate = field(init=False)
    goal_checker: GoalChecker = field(init=False)
    stand_fixes: int = 0          # fixes fused since O_b last moved
    steered: int = 0              # periods the steering command has stood at the move's angle
    stood: bool = False           # O_b stood over the last period
    plan: Plan = field(default_factory=Plan)
    fused: PoseSample | None = None   # the sample whose fix the estimate has taken
    staging: bool = False         # docking on the pallet entry's staging pose first
    entered: bool = False         # the forks went in: moves only along the goal's axis

    def __post_init__(self) -> None:
        cfg = self.config
        self.estimate = PoseEstimate(cfg.sigma_xy, cfg.sigma_theta, cfg.wheel_slip,
                                     cfg.heading_slip)
        self.reconfigure(self.config)

    def reconfigure(self, config: ControllerConfig) -> None:
        """New gains, limits or tolerances."""
        self.config = config
        estimate = self.estimate
        estimate.sigma_xy, estimate.sigma_theta = config.sigma_xy, config.sigma_theta
        estimate.wheel_slip, estimate.heading_slip = config.wheel_slip, config.heading_slip
        self.stage(self.staging)

    def stage(self, staging: bool) -> None:
        """Dock on the staging pose first (True), or on the goal itself."""
        cfg = self.config
        self.staging = staging and cfg.entry_length > 0.0
        xy, yaw = cfg.staging_tolerances if self.staging else (cfg.xy_tolerance,
                                                                cfg.yaw_tolerance)
        self.goal_checker = GoalChecker(xy, yaw, cfg.sigma_xy, cfg.sigma_theta,
                                        cfg.hold_samples, cfg.wheel_slip)

    def new_drive(self) -> None:
        """A new goal: nothing of the last drive counts."""
        self.forced = self.on_line = False
        self.restage()

    def restage(self) -> None:
        """A new goal or a restart after a fault: a pallet entry starts again from staging."""
        self.entered = False
        self.stage(True)

    @property
    def entry_goal(self) -> Pose2D:
        """The goal itself, the one a pallet entry drives to; only while a goal is set."""
        if self.goal is None:
            raise RuntimeError('a phase stepped without a goal')
        return self.goal

    @property
    def docking_goal(self) -> Pose2D:
        """The pose docked on now: the staging pose while staging, else the goal."""
        goal = self.entry_goal
        return staging_pose(goal, self.config.entry_length) if self.staging else goal

    @property
    def estimated_pose(self) -> Pose2D:
        """The estimate's pose, for the steps that run only once a stand has fused a fix."""
        if self.estimate.pose is None:
            raise RuntimeError('final approach step without a pose estimate')
        return self.estimate.pose


class Phase:
    """One mode's behaviour; subclasses set `mode` and override `step` (and `enter`)."""

    mode: Mode

    def enter(self, ctx: PhaseContext, sample: PoseSample | None, came_from: Mode) -> None:
        """Set up on a hand-over into this phase (`sample` None: a call, not a sample)."""

    def step(self, ctx: PhaseContext, sample: PoseSample) -> Step:
        """This sample's command and the next mode."""
        raise NotImplementedError(f'{self.mode.value} takes no samples')


def start_mode(ctx: PhaseContext, sample: PoseSample) -> Mode:
    """Where a drive to the goal starts: docking inside `final_radius` or on the goal's line.

    Else the laws, in the direction of the goal's side, (37)-(38). On the goal's line (within
    LINE_REACH, a straight drive along the truck's heading passing the goal within half the
    tolerance, the heading within its tolerance) the laws would curve off the line and back:
    the final approach drives it straight instead, whatever `final_radius`. A drive by the
    laws sets `ctx.direction`.
    """
    nav = sample.nav
    if nav.rho < ctx.config.final_radius:
        return Mode.HOLDING
    if not ctx.config.laws_only and on_the_line(ctx, sample.fix):
        ctx.on_line = True
        return Mode.HOLDING
    ctx.direction = goal_region(nav.alpha)                                      # (37)-(38)
    return Mode.FORWARD if ctx.direction == FORWARD else Mode.BACKWARD


def on_the_line(ctx: PhaseContext, fix: Pose2D) -> bool:
    """Whether one straight drive from `fix` docks on the goal (`start_mode`)."""
    goal, checker = ctx.docking_goal, ctx.goal_checker
    local = relative(goal, fix)                      # the truck in the goal's frame
    heading_error = wrap_angle(goal.theta - fix.theta)
    miss = abs(local.y) + abs(local.x) * abs(math.sin(heading_error))
    return (math.hypot(local.x, local.y) <= LINE_REACH
            and abs(heading_error) <= checker.yaw_tolerance
            and miss <= 0.5 * checker.xy_tolerance)
