"""A sampled-data loop on the bare kinematics (16)-(18): laws held over T, no actuator lag.

Used by the Lyapunov tests, where the claims of Sections 3-4 are about the kinematic model.
"""
from __future__ import annotations

from collections.abc import Callable
import math

from forklift_nav.core.control_laws import DriveCommand, Gains, lyapunov
from forklift_nav.core.geometry import Pose2D
from forklift_nav.core.navigation import BACKWARD, FORWARD, navigation_variables
from forklift_nav.sim.plant import Body, PlantParams

PLANT = PlantParams.from_config()
GAINS = Gains(k_v1=0.5, k_v2=5.0, k_v3=0.2, epsilon=0.005, k_bar=0.1, period=0.1,
              k_theta=1.5, phi_max=0.9)

ORIGIN = Pose2D(0.0, 0.0, 0.0)
Law = Callable[[float, float, float, int], DriveCommand]


def start_pose(rho: float, alpha: float, phi: float, direction: int,
               goal_theta: float = 0.0) -> Pose2D:
    """The pose whose navigation variables towards (0, 0, goal_theta) are (rho, alpha, phi).

    For BACKWARD, alpha and phi are those of the virtual truck (alpha - pi, phi - pi).
    """
    if direction == BACKWARD:
        alpha, phi = alpha + math.pi, phi + math.pi
    bearing = goal_theta - phi
    return Pose2D(-rho * math.cos(bearing), -rho * math.sin(bearing), bearing - alpha)


def lyapunov_along(law: Law, start: Pose2D, direction: int = FORWARD,
                   goal: Pose2D = ORIGIN, steps: int = 300,
                   substeps: int = 20, slip: bool = False) -> list[float]:
    """V of (49) at every sample of the closed loop, until rho < 0.1 mm or `steps` samples."""
    body = Body(PLANT, *map(float, start), slip=slip)
    values = []
    for _ in range(steps):
        nav = navigation_variables(Pose2D(body.x, body.y, body.theta), goal)
        values.append(lyapunov(nav.rho, nav.alpha, nav.phi, direction))
        if nav.rho < 1e-4:
            break
        v, delta = law(nav.rho, nav.alpha, nav.phi, direction)
        for _ in range(substeps):
            body.advance(v, delta, GAINS.period / substeps)
    return values
