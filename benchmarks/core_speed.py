#!/usr/bin/env python3
"""Speed of the core, measured and reported (targets from the core issue, never asserted).

    .venv/bin/python benchmarks/core_speed.py [--json]

- controller time per step: `ConfigurationController.step` on a noisy drive (target <= 50 us);
- supervision overhead: the same drive through `Supervisor` (the pose check against the wheel
  odometry, fed the feedback samples of each pose as the PLC sends them) against the bare
  controller, in % of the controller's time per step (target <= 20 %, the safety issue);
- pose check per fix: `PoseCheck.check` alone on the same drive's fixes and odometry
  (target <= 50 us of CPU, the pose-integrity issue);
- simulator speed: one 60 s scenario, closed loop, as a real-time factor (target >= 200x);
- Monte Carlo throughput: 500 trucks in one batch, simulated truck-seconds per wall second,
  the best of 3 batches (`sim.montecarlo.throughput`; target >= 20 000).
"""
from __future__ import annotations

import argparse
import json
import statistics
import time

from forklift_nav.core.controller import Mode
from forklift_nav.core.drive_joints import DriveState
from forklift_nav.core.geometry import Pose2D, yaw_to_quaternion
from forklift_nav.core.parameters import CONTROLLER
from forklift_nav.core.pose_check import PoseCheck, PoseCheckConfig
from forklift_nav.core.supervisor import Supervisor, SupervisorConfig
from forklift_nav.sim.montecarlo import throughput
from forklift_nav.sim.plant import PlantParams, Truck
from forklift_nav.sim.scenario import make_controller, run_scenario, sample_steps

Drive = list[tuple[Pose2D, list[DriveState], Pose2D | None]]
FEEDBACK_INTERVAL = 0.04     # [s] the PLC's feedback period


def _stamps(k: int, j: int, period: float) -> tuple[float, float]:
    """Feedback sample j before pose k, and pose k: their times [s] (stamps alike).

    Sample j was taken (j + 1) feedback intervals after pose k - 1, at k T.
    """
    return k * period + FEEDBACK_INTERVAL * (j + 1), (k + 1) * period


def recorded_drive() -> Drive:
    """A supervised drive to the goal: each pose with the feedback before it, and the odometry.

    Recorded through `Supervisor`, so that both benchmarks replay what it decided: the bare
    controller is given the same wheel odometry the supervisor gave it.
    """
    plant = PlantParams.from_config()
    truck = Truck(plant, (3.0, 3.0, 0.0), seed=1)
    params = CONTROLLER.resolve()
    supervisor = Supervisor(make_controller('robust'), SupervisorConfig.from_params(params))
    supervisor.on_feedback(truck.actuators.drive_state(), 0, 0.0)
    supervisor.on_goal('map', (0.0, 0.0, 0.0), yaw_to_quaternion(0.0))
    period, rate = params['period'], plant.inner_rate
    drive: Drive = []
    samples: list[DriveState] = []
    k = 0
    while supervisor.controller.mode is not Mode.REACHED and k < 1000:
        pose = Pose2D(*truck.measure())
        t = _stamps(k, 0, period)[1]
        odometry = supervisor.odometry.at(round(t * 1e9))
        v, delta = supervisor.on_pose('map', pose.x, pose.y, yaw_to_quaternion(pose.theta), t,
                                      round(t * 1e9))
        drive.append((pose, samples, None if odometry is None else odometry.pose))
        samples = []
        for j in range(1, sample_steps(k, period, rate) + 1):
            truck.step(v, delta)
            if j % 4 == 0 and len(samples) < 3:    # 25 Hz, about 3 samples per pose
                samples.append(truck.actuators.drive_state())
        k += 1
        for j, state in enumerate(samples):
            t = _stamps(k, j, period)[0]
            supervisor.on_feedback(state, round(t * 1e9), t)
    return drive


def controller_step_us(drive: Drive, repeats: int = 5) -> float:
    """Median over `repeats` of the mean step time along a noisy drive, until it is reached."""
    times = []
    for _ in range(repeats):
        controller = make_controller('robust')
        controller.set_goal(Pose2D(0.0, 0.0, 0.0))
        t0 = time.perf_counter()
        for pose, _samples, odometry in drive:
            controller.step(pose, None, odometry)
        times.append((time.perf_counter() - t0) / len(drive) * 1e6)
    return statistics.median(times)


def supervised_step_us(drive: Drive, repeats: int = 5) -> tuple[float, int]:
    """As `controller_step_us`, through the node's Supervisor with feedback; and its faults."""
    times, faults = [], 0
    quaternions = [yaw_to_quaternion(pose.theta) for pose, _, _ in drive]
    params = CONTROLLER.resolve()
    config = SupervisorConfig.from_params(params)
    period = params['period']
    for _ in range(repeats):
        supervisor = Supervisor(make_controller('robust'), config)
        supervisor.on_feedback(drive[0][1][0] if drive[0][1] else drive[1][1][0], 0, 0.0)
        supervisor.on_goal('map', (0.0, 0.0, 0.0), yaw_to_quaternion(0.0))
        t0 = time.perf_counter()
        for k, ((pose, samples, _), q) in enumerate(zip(drive, quaternions, strict=True)):
            for j, state in enumerate(samples):
                t = _stamps(k, j, period)[0]
                supervisor.on_feedback(state, round(t * 1e9), t)
            t = _stamps(k, 0, period)[1]
            supervisor.on_pose('map', pose.x, pose.y, q, t, round(t * 1e9))
        times.append((time.perf_counter() - t0) / len(drive) * 1e6)
        faults = supervisor.faults_seen
    return statistics.median(times), faults


def pose_check_us(drive: Drive, repeats: int = 5) -> float:
    """Median over `repeats` of the CPU time of one `PoseCheck.check` on the drive's fixes.

    The fixes and the odometry at their stamps are taken from a supervised replay of the
    drive first, so that only the check is timed.
    """
    params = CONTROLLER.resolve()
    calls: list[tuple[object, ...]] = []
    check = PoseCheck.check

    def record(self: PoseCheck, *args: object) -> bool:
        calls.append(args)
        return check(self, *args)

    PoseCheck.check = record          # type: ignore[method-assign]
    try:
        supervised_step_us(drive, repeats=1)
    finally:
        PoseCheck.check = check       # type: ignore[method-assign]
    times = []
    for _ in range(repeats):
        pose_check = PoseCheck(PoseCheckConfig.from_params(params))
        t0 = time.process_time()
        for args in calls:
            pose_check.check(*args)   # type: ignore[arg-type]
        times.append((time.process_time() - t0) / len(calls) * 1e6)
    return statistics.median(times)


def real_time_factor(repeats: int = 5) -> float:
    """Simulated seconds per wall second of one 60 s scenario, median over `repeats` runs."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        run_scenario((3.0, 3.0, 0.0), (0.0, 0.0, 0.0), duration=60.0)
        times.append(time.perf_counter() - t0)
    return 60.0 / statistics.median(times)


def main() -> int:
    """Run the benchmarks and print their results, as text or JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--json', action='store_true')
    args = parser.parse_args()
    drive = recorded_drive()
    bare = controller_step_us(drive)
    supervised, faults = supervised_step_us(drive)
    report = {'controller_step_us': bare, 'supervised_step_us': supervised,
              'supervision_overhead_percent': 100.0 * (supervised - bare) / bare,
              'supervision_faults': faults,
              'pose_check_us': pose_check_us(drive),
              'scenario_real_time_factor': real_time_factor(),
              'batch_truck_seconds_per_second': throughput()}
    if args.json:
        print(json.dumps(report))
    else:
        print(f"controller step:       {report['controller_step_us']:8.1f} us   (target <= 50)")
        print(f"supervised step:       {report['supervised_step_us']:8.1f} us   "
              f"(+{report['supervision_overhead_percent']:.0f} %, target <= 20 %; "
              f"{faults} faults on the honest drive)")
        print(f"pose check per fix:    {report['pose_check_us']:8.1f} us   (target <= 50, CPU)")
        print(f"60 s scenario:         {report['scenario_real_time_factor']:8.0f} x    "
              '(target >= 200 x real time)')
        print(f"500-truck Monte Carlo: {report['batch_truck_seconds_per_second']:8.0f} "
              'truck-s/s (target >= 20 000)')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
