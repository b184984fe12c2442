#!/usr/bin/env python3
"""Speed of the core, measured and reported (targets from the core issue, never asserted).

    .venv/bin/python benchmarks/core_speed.py [--json]

- controller time per step: `ConfigurationController.step` on a noisy drive (target <= 50 us);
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
from forklift_nav.core.geometry import Pose2D
from forklift_nav.sim.montecarlo import random_cases, run_batch
from forklift_nav.sim.plant import PlantParams, Truck
from forklift_nav.sim.scenario import make_controller, run_scenario


def controller_step_us(repeats: int = 5) -> float:
    """Median over `repeats` of the mean step time along a noisy drive, until it is reached."""
    plant = PlantParams.from_config()
    truck = Truck(plant, (3.0, 3.0, 0.0), seed=1)
    poses = []
    controller = make_controller('robust')
    controller.set_goal(Pose2D(0.0, 0.0, 0.0))
    while controller.mode is not Mode.REACHED:   # the poses of a real drive to the goal
        pose = Pose2D(*truck.measure())
        poses.append(pose)
        v, delta = controller.step(pose).command
        for _ in range(10):
            truck.step(v, delta)
    times = []
    for _ in range(repeats):
        controller = make_controller('robust')
        controller.set_goal(Pose2D(0.0, 0.0, 0.0))
        t0 = time.perf_counter()
        for pose in poses:
            controller.step(pose)
        times.append((time.perf_counter() - t0) / len(poses) * 1e6)
    return statistics.median(times)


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
    report = {'controller_step_us': controller_step_us(),
              'scenario_real_time_factor': real_time_factor(),
              'batch_truck_seconds_per_second': batch_throughput()}
    if args.json:
        print(json.dumps(report))
    else:
        print(f"controller step:       {report['controller_step_us']:8.1f} us   (target <= 50)")
        print(f"60 s scenario:         {report['scenario_real_time_factor']:8.0f} x    "
              '(target >= 200 x real time)')
        print(f"500-truck Monte Carlo: {report['batch_truck_seconds_per_second']:8.0f} "
              'truck-s/s (target >= 20 000)')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
