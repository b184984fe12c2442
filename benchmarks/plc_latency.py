"""Benchmark of `plc_bridge`: drive_command-to-serial latency and the bridge's CPU use.

Latency: from just before `publish()` of a drive_command in this process to the moment the
last byte of the first command frame carrying that set point is read at the pty's device end
(the emulated PLC's receive thread, which waits in select() on the pty). The bridge sends a
frame at once when a new set point arrives, on top of its fixed-rate frames, so no part of the
latency comes from the send rate; the fixed-rate gaps are reported separately.
CPU: utime + stime of the bridge process (all its threads, DDS included) from /proc/<pid>/stat
over the measurement window, as a percentage of one core. Targets: p99 <= 2 ms, CPU <= 2 %.
`--floor` also measures, for reference, the same publish to a minimal rclpy subscriber in
another process (DDS and executor only, no bridge).

    .venv/bin/python benchmarks/plc_latency.py [--duration 30] [--rate 10] [--floor] [--json]
"""
from __future__ import annotations

import argparse
from collections.abc import Callable
import json
import math
import os
from pathlib import Path
import signal
import subprocess
import sys
import tempfile
import threading
import time

import numpy as np
from proc_stats import cpu_seconds
import rclpy
from rclpy.node import Node
from rclpy.publisher import Publisher
from sensor_msgs.msg import JointState

from forklift_nav.plc.emulator import PlcEmulator
from forklift_nav.plc.protocol import ANGLE_SCALE, CommandFrame

BRIDGE = Path(sys.executable).parent / 'plc_bridge'
WHEEL_RADIUS = 0.15
SPEED = 0.5
# The reference subscriber of --floor: writes "<steering value> <monotonic time>" per message.
FLOOR_SUBSCRIBER = """
import sys, time, rclpy
from rclpy.executors import ExternalShutdownException
from sensor_msgs.msg import JointState
rclpy.init()
node = rclpy.create_node('plc_bench_floor')
out = open(sys.argv[1], 'w', buffering=1)
node.create_subscription(JointState, sys.argv[2], lambda m: out.write(
    f'{round(m.position[0] * 10000)} {time.monotonic()!r}\\n'), 10)
try:
    rclpy.spin(node)
except (KeyboardInterrupt, ExternalShutdownException):
    pass
"""


class FrameLog:
    """Arrival times of command frames at the PLC end, by steering value."""

    def __init__(self) -> None:
        self.first_seen: dict[int, float] = {}
        self.times: list[float] = []
        self._lock = threading.Lock()

    def __call__(self, command: CommandFrame, t: float) -> None:
        """Record the arrival time `t` of a frame, and of its steering value if it is new."""
        with self._lock:
            self.times.append(t)
            self.first_seen.setdefault(round(command.delta * ANGLE_SCALE), t)

    def snapshot(self) -> tuple[dict[int, float], list[float]]:
        """A copy of the first arrival times by steering value, and of all arrival times."""
        with self._lock:
            return dict(self.first_seen), list(self.times)


def wait_for(condition: Callable[[], object], what: str, timeout: float = 30.0) -> None:
    """Wait until `condition()` is true; raise RuntimeError after `timeout` seconds."""
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise RuntimeError(f'timed out waiting for {what}')
        time.sleep(0.05)


def publish_series(pub: Publisher, count: int, rate: float, skip: int = 0,
                   on_start: Callable[[], None] | None = None) -> dict[int, float]:
    """Publish `count` drive_commands at `rate`, each with a new steering value.

    Return the publish time of each value after the first `skip` (warm-up) ones.
    """
    published: dict[int, float] = {}
    t_next = time.monotonic()
    for k in range(count):
        if k == skip and on_start is not None:
            on_start()
        q = 1000 + k % 2000
        msg = JointState(name=['steering_joint', 'traction_joint'],
                         position=[q / ANGLE_SCALE, math.nan],
                         velocity=[math.nan, SPEED / WHEEL_RADIUS])
        time.sleep(max(0.0, t_next - time.monotonic()))
        t_next += 1.0 / rate
        if k >= skip:
            published[q] = time.monotonic()
        pub.publish(msg)
    time.sleep(max(0.0, t_next - time.monotonic()))
    return published


def percentiles(prefix: str, seconds: np.ndarray) -> dict[str, float]:
    """The p50, p90, p99 and max of latencies in seconds, in ms, named after `prefix`."""
    ms = seconds * 1e3
    return {f'{prefix}_p50_ms': float(np.percentile(ms, 50)),
            f'{prefix}_p90_ms': float(np.percentile(ms, 90)),
            f'{prefix}_p99_ms': float(np.percentile(ms, 99)), f'{prefix}_max_ms': float(ms.max())}


def run_bridge(node: Node, tmp: str, duration: float, rate: float,
               warmup: float) -> dict[str, float]:
    """Latency, fixed-rate frame gaps and CPU use of the bridge, at `rate` drive_commands/s."""
    log = FrameLog()
    plc = PlcEmulator(link_path=f'{tmp}/plc', on_command=log).start()
    namespace = node.get_namespace()
    proc = subprocess.Popen([str(BRIDGE), '--ros-args', '-r', f'__ns:={namespace}',
                             '-p', f'port:={plc.path}'],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    pub = node.create_publisher(JointState, f'{namespace}/drive_command', 10)
    try:
        wait_for(lambda: pub.get_subscription_count() > 0 and log.times, 'the bridge')
        start: dict[str, float] = {}
        published = publish_series(
            pub, int((warmup + duration) * rate), rate, skip=int(warmup * rate),
            on_start=lambda: start.update(cpu=cpu_seconds(proc.pid), wall=time.monotonic()))
        cpu = (cpu_seconds(proc.pid) - start['cpu']) / (time.monotonic() - start['wall'])
        idle_start = time.monotonic() + 0.5            # past the command timeout
        time.sleep(2.5)
        first_seen, times = log.snapshot()
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=10.0)
        node.destroy_publisher(pub)
        plc.stop()
    latencies = np.array([first_seen[q] - t for q, t in published.items() if q in first_seen])
    gaps = np.diff([t for t in times if t >= idle_start])
    return {'samples': int(latencies.size), 'missing': len(published) - int(latencies.size),
            **percentiles('latency', latencies),
            'fixed_rate_gap_median_ms': float(np.median(gaps) * 1e3),
            'fixed_rate_gap_max_ms': float(gaps.max() * 1e3),
            'cpu_percent': float(cpu * 100.0), 'cpu_window_s': duration,
            'drive_command_rate_hz': rate}


def run_floor(node: Node, tmp: str, duration: float, rate: float,
              warmup: float) -> dict[str, float]:
    """Latency of the same publishes to a minimal rclpy subscriber, for reference."""
    out = Path(tmp) / 'floor.txt'
    topic = f'/plc_bench_floor_{os.getpid()}'
    proc = subprocess.Popen([sys.executable, '-c', FLOOR_SUBSCRIBER, str(out), topic])
    pub = node.create_publisher(JointState, topic, 10)
    try:
        wait_for(lambda: pub.get_subscription_count() > 0, 'the reference subscriber')
        published = publish_series(pub, int((warmup + duration) * rate), rate,
                                   skip=int(warmup * rate))
        time.sleep(0.5)
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=10.0)
        node.destroy_publisher(pub)
    arrived: dict[int, float] = {}
    for line in out.read_text().splitlines():
        q, t = line.split()
        arrived.setdefault(int(q), float(t))
    return percentiles('floor', np.array([arrived[q] - t for q, t in published.items()
                                          if q in arrived]))


def main() -> None:
    """Run the benchmark and print its results, as text or JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration', type=float, default=30.0, help='measured seconds (30)')
    parser.add_argument('--rate', type=float, default=10.0, help='drive_command rate, Hz (10)')
    parser.add_argument('--warmup', type=float, default=3.0, help='unmeasured seconds (3)')
    parser.add_argument('--floor', action='store_true',
                        help='also measure a minimal rclpy subscriber, for reference')
    parser.add_argument('--json', action='store_true', help='print the results as JSON')
    args = parser.parse_args()
    # A DDS domain of its own, on this machine only (rclpy and the bridge read them at init).
    os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 100))
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    rclpy.init()
    # The bridge takes drive_command from its namespace's controller alone (plc.commander).
    node = rclpy.create_node('configuration_controller', namespace=f'/plc_bench_{os.getpid()}')
    try:
        with tempfile.TemporaryDirectory(prefix='plc_bench_') as tmp:
            r = run_bridge(node, tmp, args.duration, args.rate, args.warmup)
            if args.floor:
                r.update(run_floor(node, tmp, args.duration, args.rate, args.warmup))
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    if args.json:
        print(json.dumps(r, indent=2))
        return
    print(f'plc_bridge: drive_command publish -> last byte of the command frame at the PLC end\n'
          f'  {r["samples"]} samples ({r["missing"]} missing) at {args.rate:g} Hz: '
          f'p50 {r["latency_p50_ms"]:.2f} ms, p90 {r["latency_p90_ms"]:.2f} ms, '
          f'p99 {r["latency_p99_ms"]:.2f} ms, max {r["latency_max_ms"]:.2f} ms '
          f'(target p99 <= 2 ms)\n'
          f'  fixed-rate frames with nothing new: median gap {r["fixed_rate_gap_median_ms"]:.1f}'
          f' ms, max {r["fixed_rate_gap_max_ms"]:.1f} ms (immediate frames add no rate part)\n'
          f'  bridge CPU {r["cpu_percent"]:.2f} % of one core over {args.duration:g} s '
          f'(target <= 2 %)')
    if args.floor:
        print(f'  reference, publish -> callback of a bare rclpy subscriber: '
              f'p50 {r["floor_p50_ms"]:.2f} ms, p90 {r["floor_p90_ms"]:.2f} ms, '
              f'p99 {r["floor_p99_ms"]:.2f} ms, max {r["floor_max_ms"]:.2f} ms')


if __name__ == '__main__':
    main()
