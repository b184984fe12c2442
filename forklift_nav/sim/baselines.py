"""Baselines: well-known drive-to-pose laws from other projects, on our truck and limits.

All are unicycle laws (forward speed u of O_b, yaw rate omega), reimplemented from the
formulas in `docs/baselines.md`; no peer code is copied. The truck follows a unicycle
command exactly through v1 = u, v2 = -omega l (from (16)-(18)), and every command goes through
the same `limit_command` as ours, so the comparison is of the laws, not of the limits.

- `GracefulController`: the Park-Kuipers curvature law of the Nav2 graceful controller and
  nav2_docking, with its speed law (curvature slow-down, slow-down radius, v_min floor, omega_max
  keeping the curvature), the per-cycle forward/backward choice from the goal's side in the body
  frame, and its final phase: once within the XY tolerance (latched, as on Jazzy), turn in place
  to the goal heading.
- `DockingServerController`: the Nav2 docking server (opennav_docking), docking forward onto a
  dock at the goal. The graceful baseline drives to the staging pose 0.7 m behind the goal, to
  Nav2's goal-checker tolerances; then the same law, with the docking controller's gains, aims
  at a point 0.25 m past the goal on its axis until the truck is within 0.05 m of the goal,
  whatever its heading.
- `AstolfiController`: Corke's "driving to a configuration" (RVC3 driveconfig), the Astolfi
  polar law with the direction latched at the start and alpha clipped to +-pi/2; it stops when
  rho < 0.01 m, as its STOP block does, whatever the heading.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
import math

from forklift_nav.core.control_laws import DriveCommand, from_virtual_inputs, turn_in_place
from forklift_nav.core.controller import ControllerStatus, Mode
from forklift_nav.core.controller_config import ControllerConfig
from forklift_nav.core.geometry import compose, Pose2D
from forklift_nav.core.limits import limit_command
from forklift_nav.core.modes import INACTIVE
from forklift_nav.core.navigation import (
    FORWARD,
    goal_region,
    navigation_variables,
    NavigationVariables,
    virtual_angles,
)


@dataclass(frozen=True)
class GracefulGains:
    """Nav2 graceful controller defaults (docs/baselines.md 1.3).

    `v_max` is the law's own cap; the default leaves our `limits.v_max` in force.
    """

    k_phi: float = 2.0
    k_delta: float = 1.0
    beta: float = 0.4
    lam: float = 2.0
    v_min: float = 0.1
    omega_max: float = 1.0
    slowdown_radius: float = 1.5
    v_max: float = math.inf


# The docking server's `controller.*` defaults (docs/baselines.md 2.3), the same on Jazzy.
# Its v_max is kept, unlike GracefulGains': the target past the dock keeps the slow-down
# radius from acting, so this cap is what makes the approach slow.
DOCKING_CONTROLLER = GracefulGains(k_phi=3.0, k_delta=2.0, beta=0.4, lam=2.0, v_min=0.1,
                                   omega_max=0.75, slowdown_radius=0.25, v_max=0.25)


@dataclass(frozen=True)
class DockingGains:
    """Docking server and dock plugin defaults (docs/baselines.md 2.3)."""

    staging_x_offset: float = -0.7        # [m] staging pose on the dock's axis (behind: < 0)
    staging_yaw_offset: float = 0.0       # [rad]
    backward_projection: float = 0.25     # [m] the approach aims this far past the dock
    docking_threshold: float = 0.05       # [m] docked: this close to the dock, any heading
    prestaging_tolerance: float = 0.5     # [m, rad in one norm] nearer: no staging leg
    staging_xy_tolerance: float = 0.25    # [m] Nav2 SimpleGoalChecker, for navigate_to_pose
    staging_yaw_tolerance: float = 0.25   # [rad]


@dataclass(frozen=True)
class AstolfiGains:
    """Corke RVC3 driveconfig gains and stop rule (docs/baselines.md, section 3)."""

    k_rho: float = 1.0
    k_alpha: float = 5.0
    k_beta: float = -2.0
    stop_radius: float = 0.01


def dock_staging_pose(dock: Pose2D, gains: DockingGains) -> Pose2D:
    """The dock plugin's staging pose: the dock moved by `staging_x_offset` along its heading."""
    return compose(dock, Pose2D(gains.staging_x_offset, 0.0, gains.staging_yaw_offset))


class _UnicycleBaseline:
    """What the baselines share: goal handling, limits and the unicycle-to-truck mapping."""

    def __init__(self, config: ControllerConfig) -> None:
        self.config = config
        self.goal: Pose2D | None = None
        self.mode = Mode.IDLE
        self.direction = FORWARD
        self.command = DriveCommand(0.0, 0.0)

    def set_goal(self, goal: Pose2D) -> None:
        """Take a new goal."""
        self.goal = goal
        self.mode = Mode.STARTING
        self._on_goal(goal)

    def _on_goal(self, goal: Pose2D) -> None:
        """Hook for per-goal state."""

    def step(self, pose: Pose2D, dt: float | None = None,
             odometry: Pose2D | None = None) -> ControllerStatus:
        """One sample, like `ConfigurationController.step` (the limits over dt, at most T).

        The peers' laws use no odometry: `odometry` is taken and left alone.
        """
        del odometry
        # INACTIVE as the controller's: a peer has no fault stop, so IDLE or REACHED here.
        if self.goal is None or self.mode in INACTIVE:
            self.command = DriveCommand(0.0, self.command.delta)
            return ControllerStatus(self.mode, self.command, None, self.direction)
        nav = navigation_variables(pose, self.goal)
        wanted = self._law(pose, nav)
        if self.mode is Mode.REACHED:
            self.command = DriveCommand(0.0, self.command.delta)
        else:
            period = self.config.gains.period
            self.command = limit_command(wanted, self.command, self.config.limits,
                                         period if dt is None else min(max(dt, 0.0), period))
        return ControllerStatus(self.mode, self.command, nav, self.direction)

    def _law(self, pose: Pose2D, nav: NavigationVariables) -> DriveCommand:
        """The wanted command at `pose`; `nav` is to the goal."""
        raise NotImplementedError

    def _unicycle(self, u: float, omega: float) -> DriveCommand:
        return from_virtual_inputs(u, -omega * self.config.wheelbase, self.direction)


class GracefulController(_UnicycleBaseline):
    """Nav2 graceful / docking: Park and Kuipers' smooth control law (ICRA 2011)."""

    gains = GracefulGains()

    def _law(self, pose: Pose2D, nav: NavigationVariables) -> DriveCommand:
        return self._to_pose(nav, self.config.xy_tolerance, self.config.yaw_tolerance)

    def _to_pose(self, nav: NavigationVariables, xy_tolerance: float,
                 yaw_tolerance: float) -> DriveCommand:
        """The plugin with its goal checker: the law, then a turn in place, then REACHED."""
        cfg = self.config
        if self.mode is Mode.TURNING or nav.rho < xy_tolerance:
            self.mode = Mode.TURNING                          # XY reached, latched
            if abs(nav.heading_error) <= yaw_tolerance:
                self.mode = Mode.REACHED
                return DriveCommand(0.0, self.command.delta)
            k_theta = min(cfg.gains.k_theta, cfg.limits.turn_rate_max / abs(nav.heading_error))
            return turn_in_place(nav.heading_error, k_theta, cfg.wheelbase, self.command.delta)
        # Reverse whenever the goal lies behind the truck, decided anew every cycle.
        self.direction = goal_region(nav.alpha)
        self.mode = Mode.FORWARD if self.direction == FORWARD else Mode.BACKWARD
        return self._smooth_law(nav, self.gains)

    def _smooth_law(self, nav: NavigationVariables, g: GracefulGains) -> DriveCommand:
        """Park-Kuipers curvature and Nav2's speed law (docs 1.1), in `self.direction`."""
        alpha_v, phi_v = virtual_angles(nav.alpha, nav.phi, self.direction)
        kappa = (g.k_delta * (alpha_v - math.atan(g.k_phi * phi_v))
                 + (1.0 + g.k_phi / (1.0 + (g.k_phi * phi_v) ** 2)) * math.sin(alpha_v))
        kappa /= nav.rho
        v_max = min(g.v_max, self.config.limits.v_max)
        u = v_max / (1.0 + g.beta * abs(kappa) ** g.lam)
        u = min(u, v_max * nav.rho / g.slowdown_radius)
        u = min(max(u, g.v_min), v_max)
        omega = kappa * u
        if abs(omega) > g.omega_max:                          # keep the curvature
            omega = math.copysign(g.omega_max, omega)
            u = g.omega_max / abs(kappa)
        return self._unicycle(self.direction * u, omega)


class DockingServerController(GracefulController):
    """Nav2 opennav_docking, forward onto a dock at the goal: staging pose, then approach.

    `staging` is the present goal's staging pose; `target` the point the approach aims at.
    """

    docking = DockingGains()
    approach_gains = DOCKING_CONTROLLER

    def _on_goal(self, goal: Pose2D) -> None:
        self.staging = dock_staging_pose(goal, self.docking)
        # Past the dock, so that rho stays away from the law's singularity until docked.
        self.target = compose(goal, Pose2D(self.docking.backward_projection, 0.0, 0.0))

    def _law(self, pose: Pose2D, nav: NavigationVariables) -> DriveCommand:
        d = self.docking
        if self.mode is Mode.STARTING:
            # utils::l2Norm: the position and the heading error in one norm, m and rad alike.
            to_staging = navigation_variables(pose, self.staging)
            if math.hypot(to_staging.rho, to_staging.heading_error) < d.prestaging_tolerance:
                self.mode = Mode.APPROACHING
        if self.mode is not Mode.APPROACHING:
            wanted = self._to_pose(navigation_variables(pose, self.staging),
                                   d.staging_xy_tolerance, d.staging_yaw_tolerance)
            if self.mode is not Mode.REACHED:
                return wanted
            self.mode = Mode.APPROACHING                      # navigate_to_pose succeeded
        if nav.rho < d.docking_threshold:                     # isDocked
            self.mode = Mode.REACHED
            return DriveCommand(0.0, self.command.delta)
        self.direction = FORWARD                              # our forks dock forward
        return self._smooth_law(navigation_variables(pose, self.target), self.approach_gains)


class AstolfiController(_UnicycleBaseline):
    """Corke's driveconfig: the Astolfi law with the travel direction latched at the start."""

    gains = AstolfiGains()

    def _on_goal(self, goal: Pose2D) -> None:
        self._latched = False

    def _law(self, pose: Pose2D, nav: NavigationVariables) -> DriveCommand:
        g = self.gains
        if nav.rho < g.stop_radius:
            self.mode = Mode.REACHED
            return DriveCommand(0.0, self.command.delta)
        if not self._latched:
            self.direction = goal_region(nav.alpha)
            self.mode = Mode.FORWARD if self.direction == FORWARD else Mode.BACKWARD
            self._latched = True
        alpha_v, phi_v = virtual_angles(nav.alpha, nav.phi, self.direction)
        alpha_v = min(max(alpha_v, -0.5 * math.pi), 0.5 * math.pi)
        u = self.direction * g.k_rho * nav.rho
        omega = g.k_alpha * alpha_v + g.k_beta * phi_v
        return self._unicycle(u, omega)


BASELINE_LAWS: dict[str, Callable[[ControllerConfig], _UnicycleBaseline]] = {
    'graceful': GracefulController,
    'docking': DockingServerController,
    'astolfi': AstolfiController,
}
