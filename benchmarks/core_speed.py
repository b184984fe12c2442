#!/usr/bin/env python3
"""Speed of the core, measured and reported (targets from the core issue, never asserted).

    .venv/bin/python benchmarks/core_speed.py [--json]

- controller time per step: `ConfigurationController.step` on a noisy drive (target <= 50 us);
- supervision overhead: the same drive through `Supervisor` (the pose check against the wheel
  odometry, fed the feedback samples of each pose as the PLC sends them) against the bare
  controller, in % of the controller's time per step (target <= 20 %, the safety issue);
- simulator speed: one 60 s scenario, closed loop, as a real-time factor (target >= 200x);
- Monte Carlo throughput: 500 trucks in one batch, simulated truck-seconds per wall second
  (target >= 20 000).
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
from forklift_nav.core.supervisor import Supervisor, SupervisorConfig
from forklift_nav.sim.montecarlo import random_cases, run_batch
from forklift_nav.sim.plant import PlantParams, Truck
from forklift_nav.sim.scenario import make_controller, run_scenario, sample_steps

Drive = list[tuple[Pose2D, list[DriveState]]]


def recorded_drive() -> Drive:
    """The poses of a real drive to the goal, each with the feedback samples before it."""
    plant = PlantParams.from_config()
    truck = Truck(plant, (3.0, 3.0, 0.0), seed=1)
    drive: Drive = []
    controller = make_controller('robust')
    controller.set_goal(Pose2D(0.0, 0.0, 0.0))
    period, rate = controller.config.gains.period, plant.inner_rate
    k = 0
    while controller.mode is not Mode.REACHED:
        pose = Pose2D(*truck.measure())
        v, delta = controller.step(pose).command
        samples = []
        inner = sample_steps(k, period, rate)
        for j in range(1, inner + 1):
            truck.step(v, delta)
            if j % 4 == 0 or j == inner:    # 25 Hz, about 3 samples per pose
                samples.append(truck.actuators.drive_state())
        drive.append((pose, samples))
        k += 1
    return drive


def controller_step_us(drive: Drive, repeats: int = 5) -> float:
    """Median over `repeats` of the mean step time along a noisy drive, until it is reached."""
    times = []
    for _ in range(repeats):
        controller = make_controller('robust')
        controller.set_goal(Pose2D(0.0, 0.0, 0.0))
        t0 = time.perf_counter()
        for pose, _samples in drive:
            controller.step(pose)
        times.append((time.perf_counter() - t0) / len(drive) * 1e6)
    return statistics.median(times)


def supervised_step_us(drive: Drive, repeats: int = 5) -> tuple[float, int]:
    """As `controller_step_us`, through the node's Supervisor with feedback; and its faults."""
    times, faults = [], 0
    quaternions = [yaw_to_quaternion(pose.theta) for pose, _ in drive]
    params = CONTROLLER.resolve()
    config = SupervisorConfig.from_params(params)
    period = params['period']
    for _ in range(repeats):
        supervisor = Supervisor(make_controller('robust'), config)
        supervisor.on_feedback(drive[0][1][0], 0, 0.0)
        supervisor.on_goal('map', (0.0, 0.0, 0.0), yaw_to_quaternion(0.0))
        t0 = time.perf_counter()
        for k, ((pose, samples), q) in enumerate(zip(drive, quaternions, strict=True)):
            for j, state in enumerate(samples):
                t = k * period + 0.04 * j
                supervisor.on_feedback(state, round(t * 1e9), t)
            t = (k + 1) * period
            supervisor.on_pose('map', pose.x, pose.y, q, t, round(t * 1e9))
        times.append((time.perf_counter() - t0) / len(drive) * 1e6)
        faults = supervisor.faults_seen
    return statistics.median(times), faults


def real_time_factor(repeats: int = 5) -> float:
    """Simulated seconds per wall second of one 60 s scenario, median over `repeats` runs."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        run_scenario((3.0, 3.0, 0.0), (0.0, 0.0, 0.0), duration=60.0)
        times.append(time.perf_counter() - t0)
    return 60.0 / statistics.median(times)


def batch_throughput(trucks: int = 500, duration: float = 60.0) -> float:
    """Simulated truck-seconds per wall second of one Monte Carlo batch of `trucks` trucks."""
    cases = random_cases(trucks, seed=3)
    t0 = time.perf_counter()
    run_batch(cases, duration=duration)
    return trucks * duration / (time.perf_counter() - t0)


def main() -> int:
    """Run the three benchmarks and print their results, as text or JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--json', action='store_true')
    args = parser.parse_args()
    drive = recorded_drive()
    bare = controller_step_us(drive)
    supervised, faults = supervised_step_us(drive)
    report = {'controller_step_us': bare, 'supervised_step_us': supervised,
              'supervision_overhead_percent': 100.0 * (supervised - bare) / bare,
              'supervision_faults': faults,
              'scenario_real_time_factor': real_time_factor(),
              'batch_truck_seconds_per_second': batch_throughput()}
    if args.json:
        print(json.dumps(report))
    else:
        print(f"controller step:       {report['controller_step_us']:8.1f} us   (target <= 50)")
        print(f"supervised step:       {report['supervised_step_us']:8.1f} us   "
              f"(+{report['supervision_overhead_percent']:.0f} %, target <= 20 %; "
              f"{faults} faults on the honest drive)")
        print(f"60 s scenario:         {report['scenario_real_time_factor']:8.0f} x    "
              '(target >= 200 x real time)')
        print(f"500-truck Monte Carlo: {report['batch_truck_seconds_per_second']:8.0f} "
              'truck-s/s (target >= 20 000)')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
