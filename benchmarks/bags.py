#!/usr/bin/env python3
"""Speed of the bag tools, measured and reported (targets from issue 6, never asserted).

    .venv/bin/python benchmarks/bags.py [--duration 60] [--long] [--storage mcap|sqlite3]
        [--replay-minutes 20] [--json]

- Offline replay: `forklift_nav.replay.replay` on a synthetic drive of `--replay-minutes` of
  10 Hz poses and 20 Hz feedback (goal after goal, written with rosbags), in pose samples per
  second including reading and decoding the bag (target >= 20 000).
- Recording: the real `bag_record` process records 10 topics at 100 Hz published by this
  process (reliable, PoseStamped numbered in pose.position.x) for `--duration` seconds
  (`--long`: 10 minutes, the issue's check). Reported: messages written per second, messages
  lost (every topic must hold 0..N-1 exactly), the recorder's CPU share of one core while
  recording, its largest writer-queue backlog, and how long it took to close the bag.
"""
from __future__ import annotations

import argparse
import json
import math
import os
from pathlib import Path
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time

# A DDS domain of its own, on this machine only, before rclpy is imported.
os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 100))
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

from proc_stats import cpu_seconds

TARGET_REPLAY = 20_000.0     # pose samples per second
TOPICS, RATE = 10, 100.0     # the recording check: 10 topics at 100 Hz
NAMESPACE = '/bag_bench'


# --- offline replay ----------------------------------------------------------------------

def write_long_drive(path: Path, minutes: float) -> int:
    """A drive of the simulated truck from goal to goal under the controller; pose count.

    The closed loop of `sim.closed_loop` at 10 Hz, with the PLC's feedback every 40 ms; a new
    goal every 30 s or once the last one is reached.
    """
    import numpy as np
    from rosbags.rosbag2 import StoragePlugin, Writer

    from forklift_nav.bags import TYPESTORE
    from forklift_nav.core.drive_joints import DriveJoints
    from forklift_nav.core.geometry import yaw_to_quaternion
    from forklift_nav.core.parameters import CONTROLLER
    from forklift_nav.core.supervisor import Supervisor
    from forklift_nav.params.params_file import node_params
    from forklift_nav.sim.closed_loop import ClosedLoop, SupervisorBrain
    from forklift_nav.sim.plant import PlantParams, Truck

    t = TYPESTORE.types
    params = node_params('configuration_controller')
    brain = SupervisorBrain(Supervisor.from_params(params))
    joints = DriveJoints.from_params(CONTROLLER.defaults())
    radius = float(params['truck.wheel_radius'])
    t0 = 1_797_000_000 * 10**9
    loop = ClosedLoop(Truck(PlantParams.from_config(), (0.0, 0.0, 0.0), seed=5), [brain], 0.1,
                      t0_ns=t0, arrival_delay=1e-3, record_feedback=True)
    rng = np.random.default_rng(5)

    def header(ns: int, frame: str):
        return t['std_msgs/msg/Header'](
            stamp=t['builtin_interfaces/msg/Time'](sec=ns // 10**9, nanosec=ns % 10**9),
            frame_id=frame)

    def pose(ns: int, x: float, y: float, theta: float):
        q = yaw_to_quaternion(theta)
        return t['geometry_msgs/msg/PoseStamped'](
            header=header(ns, 'map'),
            pose=t['geometry_msgs/msg/Pose'](
                position=t['geometry_msgs/msg/Point'](x=x, y=y, z=0.0),
                orientation=t['geometry_msgs/msg/Quaternion'](*q)))

    def joint_state(ns: int, names, position, velocity):
        return t['sensor_msgs/msg/JointState'](
            header=header(ns, 'base_link'), name=list(names), position=np.array(position),
            velocity=np.array(velocity), effort=np.array([], dtype=float))

    poses = round(minutes * 600)
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conns = {name: writer.add_connection(f'/{name}', msgtype, typestore=TYPESTORE)
                 for name, msgtype in (('pose', 'geometry_msgs/msg/PoseStamped'),
                                       ('goal_pose', 'geometry_msgs/msg/PoseStamped'),
                                       ('drive_command', 'sensor_msgs/msg/JointState'),
                                       ('drive_feedback', 'sensor_msgs/msg/JointState'))}

        def write(name: str, ns: int, msg: object) -> None:
            writer.write(conns[name], ns, TYPESTORE.serialize_cdr(msg, conns[name].msgtype))

        def feedback(fed) -> None:
            for ns, _, state in fed:
                write('drive_feedback', ns, joint_state(ns, *joints.feedback(state)))

        feedback(loop.feed(-0.04))
        for k in range(poses):
            ns = t0 + round(loop.t * 1e9)
            if k % 300 == 0 or brain.supervisor.report().mode == 'reached':      # next goal
                body = loop.truck.body
                goal = (float(body.x + rng.uniform(-3, 3)), float(body.y + rng.uniform(-3, 3)),
                        float(rng.uniform(-3, 3)))
                write('goal_pose', ns - 50_000_000, pose(ns - 50_000_000, *goal))
                loop.set_goal(0, goal)
            sample = loop.sample()
            write('pose', ns + 1_000_000, pose(ns, *(a[0] for a in sample.fixes)))
            v, delta = float(sample.command[0][0]), float(sample.command[1][0])
            write('drive_command', ns + 2_000_000, joint_state(
                ns, ['steering_joint', 'traction_joint'], [delta, math.nan],
                [math.nan, v / radius]))
            feedback(sample.feedback)
    return poses


def replay_speed(minutes: float, repeats: int = 3) -> dict[str, float]:
    """Pose samples per second of the offline replay (median of `repeats`)."""
    from forklift_nav.bags.replay import replay
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / 'drive'
        poses = write_long_drive(bag, minutes)
        rates = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            result = replay(bag)
            rates.append(len(result.t) / (time.perf_counter() - t0))
        comparison = result.compare()
    return {'poses': poses, 'poses_per_second': statistics.median(rates),
            'matched': comparison.matched, 'max_difference_v': comparison.v_max}


# --- recording ---------------------------------------------------------------------------

def record_throughput(duration: float, storage: str) -> dict[str, float]:
    """bag_record against 10 topics at 100 Hz for `duration` s; what it wrote and lost."""
    from geometry_msgs.msg import PoseStamped
    import rclpy
    from rclpy.duration import Duration
    from rclpy.qos import QoSProfile
    from rclpy.serialization import deserialize_message
    from rosbags.rosbag2 import Reader

    tool = shutil.which('bag_record', path=str(Path(sys.executable).parent))
    if tool is None:
        raise SystemExit('no bag_record console script next to the interpreter')
    work = Path(tempfile.mkdtemp(prefix='bag_bench_'))
    bag = work / 'bench'
    topics = [f'topic_{k}' for k in range(TOPICS)]
    log = (work / 'bag_record.log').open('w+')
    recorder = subprocess.Popen(
        [tool, '-o', str(bag), '--storage', storage, '--topics', *topics,
         '--ros-args', '-r', f'__ns:={NAMESPACE}'], stdout=log, stderr=subprocess.STDOUT)
    rclpy.init()
    node = rclpy.create_node('bag_bench_publisher', namespace=NAMESPACE)
    try:
        pubs = [node.create_publisher(PoseStamped, t, QoSProfile(depth=100)) for t in topics]
        deadline = time.monotonic() + 60.0
        while not all(p.get_subscription_count() for p in pubs):
            if time.monotonic() > deadline or recorder.poll() is not None:
                raise SystemExit('bag_record did not subscribe; see ' + str(log.name))
            time.sleep(0.05)
        msg = PoseStamped()
        msg.header.frame_id = 'map'
        ticks = round(duration * RATE)
        cpu0, wall0 = cpu_seconds(recorder.pid), time.monotonic()
        for k in range(ticks):
            time.sleep(max(0.0, wall0 + k / RATE - time.monotonic()))
            msg.header.stamp = node.get_clock().now().to_msg()
            msg.pose.position.x = float(k)
            for publisher in pubs:
                publisher.publish(msg)
        wall = time.monotonic() - wall0
        for publisher in pubs:
            publisher.wait_for_all_acked(Duration(seconds=30.0))
        cpu = cpu_seconds(recorder.pid) - cpu0
        stop0 = time.monotonic()
        recorder.send_signal(signal.SIGINT)
        code = recorder.wait(timeout=120)
        close_s = time.monotonic() - stop0
    finally:
        if recorder.poll() is None:
            recorder.kill()
        node.destroy_node()
        rclpy.try_shutdown()
    log.seek(0)
    output = log.read()
    lost, written = 0, 0
    with Reader(bag) as reader:
        numbers: dict[str, list[int]] = {}
        for conn, _, data in reader.messages():
            numbers.setdefault(conn.topic, []).append(
                int(deserialize_message(data, PoseStamped).pose.position.x))
    for topic in topics:
        got = numbers.get(f'{NAMESPACE}/{topic}', [])
        written += len(got)
        lost += ticks - len(set(got) & set(range(ticks)))
    backlog = [line for line in output.splitlines() if 'max backlog' in line]
    size = sum(f.stat().st_size for f in bag.iterdir())
    shutil.rmtree(work, ignore_errors=True)
    return {'storage': storage, 'exit_code': code, 'seconds': wall,
            'published': ticks * TOPICS, 'written': written, 'lost': lost,
            'written_per_second': written / wall, 'recorder_cpu_percent': 100.0 * cpu / wall,
            'max_backlog': int(backlog[0].split('max backlog ')[1].split(')')[0])
            if backlog else -1,
            'close_seconds': close_s, 'bag_megabytes': size / 1e6}


def main() -> int:
    """Run both bag benchmarks and print their report, as text or JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration', type=float, default=60.0, help='[s] of recording')
    parser.add_argument('--long', action='store_true', help='record for 10 minutes')
    parser.add_argument('--storage', choices=('mcap', 'sqlite3'), default='mcap')
    parser.add_argument('--replay-minutes', type=float, default=20.0)
    parser.add_argument('--json', action='store_true')
    args = parser.parse_args()
    report = {'replay': replay_speed(args.replay_minutes),
              'record': record_throughput(600.0 if args.long else args.duration, args.storage),
              'load_average': os.getloadavg()[0]}
    if args.json:
        print(json.dumps(report))
        return 0
    r, w = report['replay'], report['record']
    print(f"offline replay:  {r['poses_per_second']:9.0f} poses/s over {r['poses']} poses "
          f"(target >= {TARGET_REPLAY:.0f}); {r['matched']} commands matched, "
          f"max v_d difference {r['max_difference_v']:.3g} m/s")
    print(f"recording ({w['storage']}): {TOPICS} topics x {RATE:.0f} Hz for "
          f"{w['seconds']:.1f} s: {w['written']} of {w['published']} written, {w['lost']} lost, "
          f"{w['written_per_second']:.0f} msg/s; recorder CPU {w['recorder_cpu_percent']:.1f} %"
          f" of a core, max backlog {w['max_backlog']}, closed in {w['close_seconds']:.2f} s, "
          f"{w['bag_megabytes']:.1f} MB, exit code {w['exit_code']}")
    print(f"load average {report['load_average']:.2f}")
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
