"""Monte Carlo of many drives at once: the plants step together as numpy arrays.

Every truck has its own controller (ours or a peer's, as `scenario.make_controller` builds
them) and its own noise (a per-sample draw, or its own bias, from the batch's seed); the plants
of all trucks step in one `Truck` batch. The two times to the goal are those of
`sim.scenario`: `time_to_reached` (the controller's `reached`) and `time_to_within_tolerance`
(the TRUE pose's last entry into the controllers' tolerance, NaN if it ends outside). A batch
is judged on the second, so that controllers without a "reached" state (the bare laws, the
peers) are judged alike. `supervised=True` puts each of our controllers behind the
node's `core.supervisor.Supervisor`, fed with the PLC's feedback every `FEEDBACK_PERIOD` and the
stamped poses, so that a batch shows the checks raise no fault on honest, noisy, slipping
drives (`faults` counts them), and, with `disturb` adding offsets to the fixes, which wrong
fixes they find and when (`first_fault_at`).
"""
from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
import math
import time
from typing import Any

import numpy as np
import numpy.typing as npt

from forklift_nav.core.controller import Mode
from forklift_nav.core.geometry import Pose2D, yaw_to_quaternion
from forklift_nav.core.parameters import CONTROLLER
from forklift_nav.core.supervisor import Supervisor, SupervisorConfig
from forklift_nav.sim.plant import PlantParams, Truck
from forklift_nav.sim.scenario import make_controller, sample_steps, sample_time, SWITCH_DEADBAND

FEEDBACK_PERIOD = 0.04   # [s] the PLC's feedback frames (docs/plc-protocol.md, PLC-5)
STANDING = 1e-3          # [m/s] a reached truck slower stands (the PD holds it within 1e-4): done

Case = tuple[tuple[float, float, float], tuple[float, float, float]]
# Offsets (3 x active trucks: x, y [m], theta [rad] in `map`) added to the fixes at sample
# time t; `active` indexes the cases still simulated, `truck` is the batch's plant.
Disturbance = Callable[[float, np.ndarray, 'Truck', Sequence[Any]], np.ndarray]


def random_cases(n: int, seed: int = 0, half_width: float = 5.0) -> list[Case]:
    """N start/goal pairs, positions uniform in a square of +-half_width m, any headings."""
    rng = np.random.default_rng(seed)
    cases = []
    for _ in range(n):
        sx, sy, gx, gy = rng.uniform(-half_width, half_width, 4)
        st, gt = rng.uniform(-math.pi, math.pi, 2)
        cases.append(((float(sx), float(sy), float(st)), (float(gx), float(gy), float(gt))))
    return cases


@dataclass
class BatchResult:
    """Per-run outcomes of a batch (arrays of length n); times as in `sim.scenario`."""

    final_xy_error: np.ndarray
    final_yaw_error: np.ndarray
    reached: np.ndarray                   # the controller reports reached at the end
    time_to_reached: np.ndarray           # NaN where the controller never reported it
    time_to_within_tolerance: npt.NDArray[np.float64]   # NaN where the true pose ends outside
    path_length: np.ndarray
    direction_switches: np.ndarray
    faults: np.ndarray                    # faults the supervisor raised (0 when not supervised)
    first_fault_at: np.ndarray            # [s] the supervisor's first fault (NaN: none)
    first_fault: list[str]                # what it said ('' for none)

    @property
    def within_tolerance(self) -> npt.NDArray[np.bool_]:
        """True where the final true pose is within the controllers' tolerance."""
        return ~np.isnan(self.time_to_within_tolerance)


def run_batch(cases: Sequence[Case], *, law: str = 'robust', duration: float = 60.0,
              noise: bool = True, noise_model: str = 'per-sample', slip: bool = True,
              seed: int = 0, plant: PlantParams | None = None, supervised: bool = False,
              disturb: Disturbance | None = None, **overrides: Any) -> BatchResult:
    """Simulate every case for `duration` seconds; `overrides` go to the controllers.

    The tolerance is the controllers' (`xy_tolerance`, `yaw_tolerance`, overridable here).
    `disturb` (supervised only) is called at every sample with the controllers of the active
    trucks and returns the offsets of their fixes; every truck then runs for `duration`.
    """
    if disturb is not None and not supervised:
        raise ValueError('disturb tests the supervisor: it needs supervised=True')
    plant = plant or PlantParams.from_config()
    first = make_controller(law, **overrides)
    xy_tolerance, yaw_tolerance = first.config.xy_tolerance, first.config.yaw_tolerance
    controllers = [first] + [type(first)(first.config) for _ in cases[1:]]
    period, rate = controllers[0].config.gains.period, plant.inner_rate
    feedback_every = round(FEEDBACK_PERIOD * plant.inner_rate)
    supervisors = ([Supervisor(c, SupervisorConfig.from_params(CONTROLLER.resolve()))
                    for c in controllers] if supervised else [])
    starts = np.array([c[0] for c in cases], dtype=float)
    goals = np.array([c[1] for c in cases], dtype=float)
    truck = Truck(plant, tuple(starts.T), slip=slip, noise=noise, noise_model=noise_model,
                  seed=seed)
    for i, (controller, goal) in enumerate(zip(controllers, goals, strict=True)):
        if supervised:
            _feed(supervisors[i], truck, i, 0, 0.0)
            supervisors[i].on_goal('map', (*goal[:2], 0.0), yaw_to_quaternion(goal[2]))
        else:
            controller.set_goal(Pose2D(*goal))
    n = len(cases)
    v_d, delta_d = np.zeros(n), np.zeros(n)
    path = np.zeros(n)
    switches = np.zeros(n, dtype=int)
    last_sign = np.zeros(n)
    entered = np.full(n, np.nan)
    reached_at = np.full(n, np.nan)
    fault_at = np.full(n, np.nan)
    fault_text = [''] * n
    xy_error, yaw_error = _errors(truck, goals)
    # The trucks still simulated (indices into the cases): a truck that reports reached and
    # stands is done, its pose and errors final, and leaves the batch (`Truck.select`).
    active = np.arange(n)
    steps = round(duration / period)
    dt = None                            # since the last sample, as `run_scenario` takes it
    for k in range(steps):
        t_k = sample_time(k, period, rate)
        # Python floats: the controllers' scalar math is several times slower on numpy's.
        measured = truck.measure()
        if disturb is not None:
            measured = tuple(np.asarray(m) + d for m, d in zip(
                measured, disturb(t_k, active, truck, [controllers[i] for i in active]),
                strict=True))
        xs, ys, thetas = (a.tolist() for a in measured)
        odom_x, odom_y, odom_theta = (a.tolist() for a in truck.read_odometry())
        for j, i in enumerate(active.tolist()):
            controller = controllers[i]
            if supervised:
                command = supervisors[i].on_pose(
                    'map', xs[j], ys[j], yaw_to_quaternion(thetas[j]), t_k, round(t_k * 1e9))
                if command is None:      # a simulated fix is finite, planar and in `map`
                    raise RuntimeError(f'the supervisor of truck {i} refused its fix at {t_k} s')
                v_d[i], delta_d[i] = command
                if supervisors[i].faults and math.isnan(fault_at[i]):
                    fault_at[i], fault_text[i] = t_k, supervisors[i].fault
            elif controller.mode is not Mode.REACHED:   # a reached goal holds its command
                v_d[i], delta_d[i] = controller.step(
                    Pose2D(xs[j], ys[j], thetas[j]), dt,
                    Pose2D(odom_x[j], odom_y[j], odom_theta[j])).command
            if controller.mode is Mode.REACHED and math.isnan(reached_at[i]):
                reached_at[i] = round(t_k, 9)     # as `run_scenario` gives it
        forward = v_d[active] * np.cos(delta_d[active])
        sign = np.where(np.abs(forward) < SWITCH_DEADBAND, 0.0, np.sign(forward))
        switches[active] += (sign != 0) & (last_sign[active] != 0) & (sign != last_sign[active])
        last_sign[active] = np.where(sign != 0, sign, last_sign[active])
        inner = sample_steps(k, period, rate)
        dt = inner / rate
        v_cmd, delta_cmd = v_d[active], delta_d[active]
        for j in range(1, inner + 1):
            x0, y0 = truck.body.x, truck.body.y
            truck.step(v_cmd, delta_cmd)
            path[active] += np.hypot(truck.body.x - x0, truck.body.y - y0)
            if supervised and j % feedback_every == 0:
                t = t_k + j / rate
                for jj, i in enumerate(active.tolist()):
                    _feed(supervisors[i], truck, jj, round(t * 1e9), t)
        xy_error[active], yaw_error[active] = _errors(truck, goals[active])
        inside = (xy_error[active] <= xy_tolerance) & (yaw_error[active] <= yaw_tolerance)
        now = round(sample_time(k + 1, period, rate), 9)   # as `run_scenario` gives it
        entered[active] = np.where(inside, np.where(np.isnan(entered[active]), now,
                                                    entered[active]), np.nan)
        done = (~np.isnan(reached_at[active]) & (v_cmd == 0.0)
                & (np.abs(truck.actuators.v) < STANDING))
        if done.any() and disturb is None:   # a disturbed truck is still checked when done
            truck.select(~done)
            active = active[~done]
            if active.size == 0:
                break
    faults = np.array([s.faults_seen for s in supervisors] if supervised else np.zeros(n),
                      dtype=int)
    reached = np.array([c.mode is Mode.REACHED for c in controllers])
    return BatchResult(final_xy_error=xy_error, final_yaw_error=yaw_error, reached=reached,
                       time_to_reached=reached_at, time_to_within_tolerance=entered,
                       path_length=path, direction_switches=switches, faults=faults,
                       first_fault_at=fault_at, first_fault=fault_text)


def throughput(trucks: int = 500, duration: float = 60.0, runs: int = 3) -> float:
    """Simulated truck-seconds per wall second of a batch of `trucks`: the best of `runs`.

    The least disturbed run: this machine's speed varies by a third from one run to the next.
    """
    cases = random_cases(trucks, seed=3)
    walls = []
    for _ in range(runs):
        t0 = time.perf_counter()
        run_batch(cases, duration=duration)
        walls.append(time.perf_counter() - t0)
    return trucks * duration / min(walls)


def _feed(supervisor: Supervisor, truck: Truck, i: int, stamp_ns: int, now: float) -> None:
    """Truck i's drive state, as the PLC reports it, to its supervisor."""
    supervisor.on_feedback(truck.actuators.drive_state(i), stamp_ns, now)


def _errors(truck: Truck, goals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """True position and heading errors of every truck."""
    x, y, theta = truck.pose
    yaw_error = np.abs((goals[:, 2] - theta + math.pi) % (2 * math.pi) - math.pi)
    return np.hypot(x - goals[:, 0], y - goals[:, 1]), yaw_error
