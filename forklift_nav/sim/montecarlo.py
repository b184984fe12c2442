"""Monte Carlo of many drives at once: the plants step together as numpy arrays.

Every truck has its own controller (ours or a peer's, as `scenario.make_controller` builds
them) and its own noise (a per-sample draw, or its own bias, from the batch's seed); the plants
of all trucks step in one `Truck` batch. The two times to the goal are those of
`sim.scenario`: `time_to_reached` (the controller's `reached`) and `time_to_within_tolerance`
(the TRUE pose's last entry into the controllers' tolerance, NaN if it ends outside). A batch
is judged on the second, so that controllers without a "reached" state (the bare laws, the
peers) are judged alike. `supervised=True` puts each of our controllers behind the
node's `core.supervisor.Supervisor`, fed with the PLC's feedback and the stamped poses as
`sim.closed_loop.ClosedLoop` feeds them, so that a batch shows the checks raise no fault on
honest, noisy, slipping drives (`faults` counts them), and, with `disturb` adding offsets to
the fixes, which wrong fixes they find and when (`first_fault_at`).
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
import math
import time
from typing import Any

import numpy as np
import numpy.typing as npt

from forklift_nav.core.controller import Mode
from forklift_nav.core.parameters import CONTROLLER
from forklift_nav.core.supervisor import Supervisor, SupervisorConfig
from forklift_nav.sim.closed_loop import ClosedLoop, ControllerBrain, Disturbance, SupervisorBrain
from forklift_nav.sim.plant import PlantParams, Truck
from forklift_nav.sim.scenario import make_controller

STANDING = 1e-3          # [m/s] a reached truck slower stands (the PD holds it within 1e-4): done

Case = tuple[tuple[float, float, float], tuple[float, float, float]]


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
    entry_lateral: npt.NDArray[np.float64]    # [m] over a pallet entry (NaN: none), TRUE pose
    entry_heading: npt.NDArray[np.float64]    # [rad] likewise
    entry_trace: list[tuple[np.ndarray, npt.NDArray[np.float64], npt.NDArray[np.float64]]]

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
    controllers = [first] + [type(first)(first.config) for _ in cases[1:]]
    brains: list[ControllerBrain] | list[SupervisorBrain]
    if supervised:
        config = SupervisorConfig.from_params(CONTROLLER.resolve())
        brains = [SupervisorBrain(Supervisor(c, config)) for c in controllers]
    else:
        brains = [ControllerBrain(c) for c in controllers]
    starts = np.array([c[0] for c in cases], dtype=float)
    truck = Truck(plant, tuple(starts.T), slip=slip, noise=noise, noise_model=noise_model,
                  seed=seed)
    loop = ClosedLoop(truck, brains, first.config.gains.period, disturb=disturb)
    loop.feed()                          # the PLC's first frame, before the goal
    for i, case in enumerate(cases):
        loop.set_goal(i, case[1])
    # A truck that reports reached and stands is done, its pose and errors final, and leaves
    # the batch (`ClosedLoop.retire`); a disturbed one is still checked when done.
    for _ in range(round(duration / loop.period)):
        sample = loop.sample()
        v_cmd = sample.command[0]
        done = (~np.isnan(loop.reached_at[loop.active]) & (v_cmd == 0.0)
                & (np.abs(truck.actuators.v) < STANDING))
        if done.any() and disturb is None:
            loop.retire(done)
            if loop.active.size == 0:
                break
    n = len(cases)
    faults, fault_at, fault_text = np.zeros(n, dtype=int), np.full(n, np.nan), [''] * n
    if supervised:
        for i, brain in enumerate(brains):
            assert isinstance(brain, SupervisorBrain)
            faults[i] = brain.supervisor.faults_seen
            fault_at[i], fault_text[i] = brain.first_fault_at, brain.first_fault
    return BatchResult(final_xy_error=loop.xy_error, final_yaw_error=loop.yaw_error,
                       reached=np.array([b.mode is Mode.REACHED for b in brains]),
                       time_to_reached=loop.reached_at,
                       time_to_within_tolerance=loop.entered_at,
                       path_length=loop.path_length,
                       direction_switches=loop.direction_switches, faults=faults,
                       first_fault_at=fault_at, first_fault=fault_text,
                       entry_lateral=loop.entry_lateral, entry_heading=loop.entry_heading,
                       entry_trace=loop.entry_trace)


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
