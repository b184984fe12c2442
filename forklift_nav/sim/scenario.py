"""Closed-loop simulation of one drive to a goal: the plant of Section 5.1 under the controller.

The outer loop runs at T (`period`, 0.125 s), sampling the NAV200 reading and holding its
command; the PLC's inner loop and the plant run at 100 Hz. `ScenarioResult.to_json` gives the
keys other tools rely on: `final_pose` (the TRUE pose [x, y, theta] at the end), `reached`
(the controller says so at the end), the two times to the goal below, `path_length` (m),
`direction_switches` (how often the truck's travel direction, the sign of v cos(delta),
flipped) and `mode_times` (s spent in each controller mode, by the modes' status names).

Two times to the goal, named alike in `sim.montecarlo` and docs/results.md:
- `time_to_reached`: the first sample at which the controller reports `reached` (s or null);
- `time_to_within_tolerance`: from when the TRUE pose stays within the controller's
  `xy_tolerance` and `yaw_tolerance` to the end (its last entry), sampled at T after each
  period; null if it ends outside. Laws without a reached state (the paper's laws alone) have
  only this one.
The command line is `forklift_nav.tools.scenario_cli`.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
import math
from pathlib import Path
from typing import Any

from forklift_nav.core.controller import ConfigurationController, Mode
from forklift_nav.core.controller_config import ControllerConfig
from forklift_nav.core.geometry import wrap_angle
from forklift_nav.core.parameters import CONTROLLER
from forklift_nav.sim.baselines import BASELINE_LAWS
from forklift_nav.sim.closed_loop import ClosedLoop, ControllerBrain
from forklift_nav.sim.plant import PlantParams, Truck

LAWS = ('robust', 'nominal', *BASELINE_LAWS)

# Controller overrides for the paper's simulated truck, which has no speed or acceleration
# limit. Our controller still plans the steering at 8 rad/s, a ramp that the PLC's PD of
# Section 5.1 follows within milliseconds.
UNLIMITED_TRUCK = {'limits.v_max': 10.0, 'limits.a_max': 1000.0, 'limits.delta_rate_max': 8.0}
# The laws alone: no final approach, no progress watchdog, alpha' as printed.
LAWS_ALONE = {'final_radius': 0.0, 'progress_timeout': 1e9, 'phi_max': 1e9}
# The paper's simulation of Section 5.1: the laws alone on the unlimited truck.
PAPERS_LAWS = {**UNLIMITED_TRUCK, 'limits.delta_rate_max': 1000.0,
               'limits.steering_error_max': 0.5 * math.pi - 1e-6, **LAWS_ALONE}


@dataclass
class Trace:
    """Samples at the controller rate, for plots and tests."""

    t: list[float] = field(default_factory=list)
    true_pose: list[tuple[float, float, float]] = field(default_factory=list)
    measured: list[tuple[float, float, float]] = field(default_factory=list)
    v_d: list[float] = field(default_factory=list)
    delta_d: list[float] = field(default_factory=list)
    v: list[float] = field(default_factory=list)
    delta: list[float] = field(default_factory=list)
    mode: list[str] = field(default_factory=list)
    nav: list[tuple[float, float, float] | None] = field(default_factory=list)


@dataclass
class ScenarioResult:
    """What a run ends with; `to_json` gives the runner's JSON contract."""

    start: tuple[float, float, float]
    goal: tuple[float, float, float]
    law: str
    final_pose: tuple[float, float, float]
    reached: bool
    time_to_reached: float | None
    time_to_within_tolerance: float | None
    path_length: float
    direction_switches: int
    final_xy_error: float
    final_yaw_error: float
    mode_times: dict[str, float] = field(default_factory=dict)
    trace: Trace | None = None

    def to_json(self) -> dict[str, Any]:
        """The result without the trace, as plain JSON types."""
        data = asdict(self)
        data.pop('trace')
        return data

    def pose_at(self, t: float) -> tuple[float, float, float]:
        """The true pose at the first trace sample at or after time t."""
        if self.trace is None:
            raise ValueError('run the scenario with record=True')
        for stamp, pose in zip(self.trace.t, self.trace.true_pose, strict=True):
            if stamp >= t - 1e-9:
                return pose
        return self.trace.true_pose[-1]


def make_controller(law: str, params_file: Path | str | None = None,
                    **overrides: Any) -> Any:
    """The controller for `law`: ours (robust or nominal) or one of the peers' baselines."""
    params = CONTROLLER.resolve(params_file)
    if law in BASELINE_LAWS:
        return BASELINE_LAWS[law](ControllerConfig.from_params(params, **overrides))
    config = ControllerConfig.from_params({**params, 'law': law}, **overrides)
    return ConfigurationController(config)


def run_scenario(start: Sequence[float], goal: Sequence[float], *, duration: float = 60.0,
                 law: str = 'robust', noise: bool = True, noise_model: str = 'per-sample',
                 slip: bool = True, seed: int = 0, record: bool = False,
                 params_file: Path | str | None = None, plant: PlantParams | None = None,
                 **overrides: Any) -> ScenarioResult:
    """Simulate the closed loop from `start` to `goal` (x, y, theta) for `duration` seconds.

    `noise_model` is one of `sim.plant.NOISE_MODELS`, drawn from `seed`. `overrides` are
    controller parameters (k_v1, xy_tolerance, ...) replacing the file's.
    """
    plant = plant or PlantParams.from_config(params_file)
    brain = ControllerBrain(make_controller(law, params_file, **overrides))
    sx, sy, stheta = (float(a) for a in start)
    start_pose = (sx, sy, stheta)
    truck = Truck(plant, start_pose, slip=slip, noise=noise,
                  noise_model=noise_model, seed=seed)
    loop = ClosedLoop(truck, [brain], brain.controller.config.gains.period)
    gx, gy, gtheta = (float(a) for a in goal)
    goal_pose = (gx, gy, gtheta)
    loop.set_goal(0, goal_pose)
    trace = Trace() if record else None
    for _ in range(round(duration / loop.period)):
        sample = loop.sample()
        if trace is not None:
            status = brain.status
            trace.t.append(sample.t)
            trace.true_pose.append(sample.true_pose)
            trace.measured.append((sample.fixes[0][0], sample.fixes[1][0], sample.fixes[2][0]))
            trace.v_d.append(float(sample.command[0][0]))
            trace.delta_d.append(float(sample.command[1][0]))
            trace.v.append(sample.wheel[0])
            trace.delta.append(sample.wheel[1])
            trace.mode.append(status.mode.value)
            trace.nav.append(None if status.nav is None else status.nav[:3])
    x, y, theta = truck.pose
    time_to_reached, time_to_within = (None if math.isnan(t) else float(t)
                                       for t in (loop.reached_at[0], loop.entered_at[0]))
    return ScenarioResult(
        start=start_pose, goal=goal_pose, law=law,
        final_pose=(x, y, wrap_angle(theta)), reached=brain.controller.mode is Mode.REACHED,
        time_to_reached=time_to_reached, time_to_within_tolerance=time_to_within,
        path_length=float(loop.path_length[0]),
        direction_switches=int(loop.direction_switches[0]),
        final_xy_error=float(loop.xy_error[0]), final_yaw_error=float(loop.yaw_error[0]),
        mode_times={mode: round(seconds, 9) for mode, seconds in loop.mode_times[0].items()},
        trace=trace)


def summary(result: ScenarioResult) -> str:
    """A few readable lines about a run."""
    x, y, theta = result.final_pose
    reached = (f'reached after {result.time_to_reached:.1f} s' if result.reached
               else 'NOT reached')
    within = ('ends outside the tolerance' if result.time_to_within_tolerance is None
              else f'within the tolerance from {result.time_to_within_tolerance:.1f} s on')
    modes = ', '.join(f'{mode} {t:.1f} s' for mode, t in result.mode_times.items())
    return '\n'.join([
        f'{result.law} law: start {result.start} -> goal {result.goal}: {reached}',
        f'  final true pose   x={x:.4f} m  y={y:.4f} m  theta={theta:.4f} rad',
        f'  final error       {result.final_xy_error:.4f} m, {result.final_yaw_error:.4f} rad; '
        f'{within}',
        f'  path length       {result.path_length:.2f} m, '
        f'{result.direction_switches} direction switches',
        f'  modes             {modes}'])
