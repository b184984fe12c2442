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
from forklift_nav.core.geometry import Pose2D, wrap_angle
from forklift_nav.core.parameters import CONTROLLER
from forklift_nav.sim.baselines import BASELINE_LAWS
from forklift_nav.sim.plant import PlantParams, Truck

LAWS = ('robust', 'nominal', *BASELINE_LAWS)
SWITCH_DEADBAND = 0.01  # [m/s] of v cos(delta): slower motion is no direction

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


def sample_steps(k: int, period: float, inner_rate: float) -> int:
    """PLC cycles from outer sample k to sample k + 1.

    T need not be a whole number of cycles (0.125 s at 100 Hz is 12.5): sample k falls on the
    cycle nearest k T, so the samples are 12 and 13 cycles apart and the simulated time keeps
    up with k T instead of losing 5 ms a sample.
    """
    return round((k + 1) * period * inner_rate) - round(k * period * inner_rate)


def sample_time(k: int, period: float, inner_rate: float) -> float:
    """The simulated time of outer sample k [s]: on the PLC cycle nearest k T."""
    return round(k * period * inner_rate) / inner_rate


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
    controller = make_controller(law, params_file, **overrides)
    cfg = controller.config
    period, rate = cfg.gains.period, plant.inner_rate
    sx, sy, stheta = (float(a) for a in start)
    start_pose = (sx, sy, stheta)
    truck = Truck(plant, start_pose, slip=slip, noise=noise,
                  noise_model=noise_model, seed=seed)
    goal_pose = Pose2D(*(float(a) for a in goal))
    controller.set_goal(goal_pose)
    trace = Trace() if record else None
    time_to_reached = time_to_within = None
    mode_times: dict[str, float] = {}
    path_length = 0.0
    switches, last_sign = 0, 0
    dt = None                            # since the last sample: none before the first
    for k in range(round(duration / period)):
        t = sample_time(k, period, rate)
        measured = Pose2D(*truck.measure())
        status = controller.step(measured, dt, Pose2D(*truck.read_odometry()))
        if status.mode is Mode.REACHED and time_to_reached is None:
            time_to_reached = round(t, 9)
        v_d, delta_d = status.command
        forward = v_d * math.cos(delta_d)
        sign = 0 if abs(forward) < SWITCH_DEADBAND else (1 if forward > 0 else -1)
        if sign and last_sign and sign != last_sign:
            switches += 1
        last_sign = sign or last_sign
        if trace is not None:
            trace.t.append(t)
            trace.true_pose.append(truck.pose)
            trace.measured.append((measured.x, measured.y, measured.theta))
            trace.v_d.append(v_d)
            trace.delta_d.append(delta_d)
            trace.v.append(truck.actuators.v)
            trace.delta.append(truck.actuators.delta)
            trace.mode.append(status.mode.value)
            trace.nav.append(None if status.nav is None else status.nav[:3])
        inner = sample_steps(k, period, rate)
        dt = inner / rate
        mode_times[status.mode.value] = mode_times.get(status.mode.value, 0.0) + dt
        for _ in range(inner):
            x0, y0 = truck.body.x, truck.body.y
            truck.step(v_d, delta_d)
            path_length += math.hypot(truck.body.x - x0, truck.body.y - y0)
        x, y, theta = truck.pose
        inside = (math.hypot(x - goal_pose.x, y - goal_pose.y) <= cfg.xy_tolerance
                  and abs(wrap_angle(goal_pose.theta - theta)) <= cfg.yaw_tolerance)
        if not inside:
            time_to_within = None
        elif time_to_within is None:
            time_to_within = round(sample_time(k + 1, period, rate), 9)
    x, y, theta = truck.pose
    final = (x, y, wrap_angle(theta))
    return ScenarioResult(
        start=start_pose, goal=(goal_pose.x, goal_pose.y, goal_pose.theta), law=law,
        final_pose=final, reached=controller.mode is Mode.REACHED,
        time_to_reached=time_to_reached, time_to_within_tolerance=time_to_within,
        path_length=path_length, direction_switches=switches,
        final_xy_error=math.hypot(x - goal_pose.x, y - goal_pose.y),
        final_yaw_error=abs(wrap_angle(goal_pose.theta - theta)),
        mode_times={mode: round(seconds, 9) for mode, seconds in mode_times.items()},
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
