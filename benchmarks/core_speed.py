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
from dataclasses import dataclass
import json
import statistics
import time

from forklift_nav.core.controller import Mode
from forklift_nav.core.drive_joints import DriveState
from forklift_nav.core.geometry import Pose2D, yaw_to_quaternion
from forklift_nav.core.parameters import CONTROLLER
from forklift_nav.core.pose_check import PoseCheck, PoseCheckConfig
from forklift_nav.core.supervisor import Supervisor, SupervisorConfig
from forklift_nav.sim.closed_loop import ClosedLoop, SupervisorBrain
from forklift_nav.sim.montecarlo import throughput
from forklift_nav.sim.plant import PlantParams, Truck
from forklift_nav.sim.scenario import make_controller, run_scenario

Feedback = list[tuple[int, DriveState]]          # (stamp [ns], state)


@dataclass
class Drive:
    """A supervised drive as its supervisor saw it, for replays that time the core."""

    first_feedback: Feedback                     # the PLC's frame before the goal
    # Each fix (its stamp [ns], the pose, the wheel odometry at it) and the frames after it.
    samples: list[tuple[int, Pose2D, Pose2D | None, Feedback]]


def recorded_drive() -> Drive:
    """A supervised drive to the goal (`sim.closed_loop`), until the controller says reached.

    Recorded through `Supervisor`, so that both benchmarks replay what it decided: the bare
    controller is given the same wheel odometry the supervisor gave it.
    """
    params = CONTROLLER.resolve()
    brain = SupervisorBrain(Supervisor(make_controller('robust'),
                                       SupervisorConfig.from_params(params)))
    loop = ClosedLoop(Truck(PlantParams.from_config(), (3.0, 3.0, 0.0), seed=1), [brain],
                      params['period'], record_feedback=True)
    drive = Drive([(ns, state) for ns, _, state in loop.feed()], [])
    loop.set_goal(0, (0.0, 0.0, 0.0))
    while brain.mode is not Mode.REACHED and loop.k < 1000:
        sample = loop.sample()
        odometry = brain.supervisor.odometry.at(sample.stamp_ns)
        fix = Pose2D(*(axis[0] for axis in sample.fixes))
        drive.samples.append((sample.stamp_ns, fix, None if odometry is None else odometry.pose,
                              [(ns, state) for ns, _, state in sample.feedback]))
    return drive


def controller_step_us(drive: Drive, repeats: int = 5) -> float:
    """Median over `repeats` of the mean step time along a noisy drive, until it is reached."""
    times = []
    for _ in range(repeats):
        controller = make_controller('robust')
        controller.set_goal(Pose2D(0.0, 0.0, 0.0))
        t0 = time.perf_counter()
        for _stamp, pose, odometry, _feedback in drive.samples:
            controller.step(pose, None, odometry)
        times.append((time.perf_counter() - t0) / len(drive.samples) * 1e6)
    return statistics.median(times)


def supervised_step_us(drive: Drive, repeats: int = 5) -> tuple[float, int]:
    """As `controller_step_us`, through the node's Supervisor with feedback; and its faults."""
    times, faults = [], 0
    quaternions = [yaw_to_quaternion(pose.theta) for _, pose, _, _ in drive.samples]
    config = SupervisorConfig.from_params(CONTROLLER.resolve())
    for _ in range(repeats):
        supervisor = Supervisor(make_controller('robust'), config)
        for ns, state in drive.first_feedback:
            supervisor.on_feedback(state, ns, ns * 1e-9)
        supervisor.on_goal('map', (0.0, 0.0, 0.0), yaw_to_quaternion(0.0))
        t0 = time.perf_counter()
        for (stamp, pose, _, feedback), q in zip(drive.samples, quaternions, strict=True):
            supervisor.on_pose('map', pose.x, pose.y, q, stamp * 1e-9, stamp)
            for ns, state in feedback:
                supervisor.on_feedback(state, ns, ns * 1e-9)
        times.append((time.perf_counter() - t0) / len(drive.samples) * 1e6)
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
