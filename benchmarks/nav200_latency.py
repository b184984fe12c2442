"""Added latency and CPU use of the nav200_driver, against the emulator over a pty.

Latency: from the moment the emulator has written the last byte of a position reply to the
pty, to the moment a subscriber in another process receives the resulting PoseStamped (both
on CLOCK_MONOTONIC, which all processes share). Each reply carries a unique x, so every
received pose is matched to exactly one reply. CPU: the driver process's user+system time
from /proc/<pid>/stat over the measurement window, as a share of one core.

For scale, a baseline follows: the same subscriber fed by a bare rclpy publisher process
(PoseStamped at the same rate, timed just before `publish`). That is the floor ROS 2 itself
sets between two Python processes on this machine; the driver's share is the difference.
The load average is reported too: on a shared 2-core machine it dominates the p99.

    .venv/bin/python benchmarks/nav200_latency.py [--duration 30] [--rate 10] [--json]
        [--no-baseline]

Targets (issue 3): latency p99 <= 2 ms, driver CPU <= 2 % of one core at 10 Hz.
"""
from __future__ import annotations

import argparse
import itertools
import json
import os
from pathlib import Path
import shutil
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from typing import Any

from proc_stats import cpu_seconds

TARGET_P99_MS = 2.0
TARGET_CPU_PERCENT = 2.0
NAMESPACE = '/nav200_bench'


def run_subscriber(topic: str) -> int:
    """Subscriber mode: print 'x_mm receive_ns' for every pose, until SIGINT."""
    from geometry_msgs.msg import PoseStamped
    import rclpy
    from rclpy.qos import qos_profile_sensor_data

    rclpy.init()
    node = rclpy.create_node('nav200_latency_subscriber')

    def on_pose(msg: PoseStamped) -> None:
        received = time.monotonic_ns()
        print(f'{round(msg.pose.position.x * 1000.0)} {received}', flush=True)

    node.create_subscription(PoseStamped, topic, on_pose, qos_profile_sensor_data)
    print('ready', flush=True)
    return spin(node)


def spin(node: Any) -> int:
    """Spin a node until Ctrl-C or SIGTERM, then release it and rclpy; exit code 0."""
    import rclpy
    from rclpy.executors import ExternalShutdownException
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def run_publisher(topic: str, rate: float) -> int:
    """Publisher mode (the baseline): publish poses with a unique x, print 'x_mm publish_ns'."""
    from geometry_msgs.msg import PoseStamped
    import rclpy
    from rclpy.qos import qos_profile_system_default

    rclpy.init()
    node = rclpy.create_node('nav200_latency_publisher')
    publisher = node.create_publisher(PoseStamped, topic, qos_profile_system_default)
    counter = itertools.count()

    def tick() -> None:
        msg = PoseStamped()
        msg.header.frame_id = 'map'
        msg.header.stamp = node.get_clock().now().to_msg()
        n = next(counter)
        msg.pose.position.x = n / 1000.0
        msg.pose.orientation.w = 1.0
        sent = time.monotonic_ns()
        publisher.publish(msg)
        print(f'{n} {sent}', flush=True)

    node.create_timer(1.0 / rate, tick)
    return spin(node)


def percentile(values: list[float], q: float) -> float:
    """The q-quantile (0..1) by linear interpolation."""
    ordered = sorted(values)
    position = q * (len(ordered) - 1)
    low = int(position)
    high = min(low + 1, len(ordered) - 1)
    return ordered[low] + (ordered[high] - ordered[low]) * (position - low)


def stop(proc: subprocess.Popen) -> None:
    """Stop a process with SIGINT, and kill it if it has not exited within 15 s."""
    from forklift_nav.tools.truck_graph import interrupt  # rclpy: after the domain is set
    interrupt(proc, 15.0)


class Subscriber:
    """The subscriber process and the receive times it reports, by x in mm."""

    def __init__(self, topic: str) -> None:
        self.received: dict[int, int] = {}
        self.first = threading.Event()
        self.proc = subprocess.Popen([sys.executable, __file__, '--subscriber', topic],
                                     stdout=subprocess.PIPE, text=True)
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            if not line.startswith('ready'):
                x_mm, stamp = line.split()
                self.received[int(x_mm)] = int(stamp)
                self.first.set()

    def wait_first(self) -> None:
        """Wait for the first pose to arrive; exit if none does within 60 s."""
        if not self.first.wait(timeout=60.0):
            raise SystemExit('no pose reached the subscriber within 60 s')


def summary(latencies: list[float]) -> dict[str, float]:
    """The p50, p99, max, min and mean of `latencies`, to 3 decimals; exit if there are none."""
    if not latencies:
        raise SystemExit('no pose was matched to a reply')
    return {'p50': round(percentile(latencies, 0.5), 3),
            'p99': round(percentile(latencies, 0.99), 3), 'max': round(max(latencies), 3),
            'min': round(min(latencies), 3), 'mean': round(statistics.fmean(latencies), 3)}


def measure_baseline(duration: float, rate: float, warmup: float) -> dict[str, object]:
    """Bare rclpy publisher -> the same subscriber: the transport floor."""
    topic = f'{NAMESPACE}/baseline'
    subscriber = Subscriber(topic)
    publisher = subprocess.Popen([sys.executable, __file__, '--publisher', topic, repr(rate)],
                                 stdout=subprocess.PIPE, text=True)
    sent: dict[int, int] = {}

    def read_publisher() -> None:
        for line in publisher.stdout:
            x_mm, stamp = line.split()
            sent[int(x_mm)] = int(stamp)

    threading.Thread(target=read_publisher, daemon=True).start()
    try:
        subscriber.wait_first()
        time.sleep(warmup)
        start = max(sent, default=0)
        time.sleep(duration)
        end = max(sent, default=0)
        time.sleep(0.5)
    finally:
        stop(publisher)
        stop(subscriber.proc)
    latencies = [(subscriber.received[n] - sent[n]) / 1e6 for n in range(start + 1, end + 1)
                 if n in sent and n in subscriber.received]
    return {'messages': end - start, 'matched': len(latencies),
            'latency_ms': summary(latencies)}


def measure(duration: float, rate: float, warmup: float) -> dict[str, object]:
    """Latency and CPU use of the nav200_driver against the emulator, and the targets met."""
    from forklift_nav.nav200.emulator import Nav200Emulator

    driver_exe = shutil.which('nav200_driver', path=str(Path(sys.executable).parent))
    if driver_exe is None:
        raise SystemExit('no nav200_driver next to this interpreter: run scripts/setup_venv.sh')
    counter = itertools.count()

    def pose_source() -> tuple[float, float, float]:
        return next(counter) / 1000.0, 0.0, 0.0  # a unique x (in whole mm) per reply

    folder = tempfile.mkdtemp(prefix='nav200_bench_')
    emulator = Nav200Emulator(pose_source, os.path.join(folder, 'nav200')).start()
    driver = subscriber = None
    try:
        driver = subprocess.Popen(
            [driver_exe, '--ros-args', '-r', f'__ns:={NAMESPACE}', '-p',
             f'port:={emulator.path}', '-p', f'rate:={rate!r}'],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        subscriber = Subscriber(f'{NAMESPACE}/pose')
        subscriber.wait_first()
        time.sleep(warmup)  # let discovery and the first allocations settle
        first = len(emulator.sent_positions)
        load0 = os.getloadavg()[0]
        cpu0, wall0 = cpu_seconds(driver.pid), time.monotonic()
        time.sleep(duration)
        cpu1, wall1 = cpu_seconds(driver.pid), time.monotonic()
        load1 = os.getloadavg()[0]
        last = len(emulator.sent_positions)
        time.sleep(0.5)  # the last replies' poses are still on their way
    finally:
        if subscriber is not None:
            stop(subscriber.proc)
        if driver is not None:
            stop(driver)
        emulator.stop()
        shutil.rmtree(folder, ignore_errors=True)

    window = list(emulator.sent_positions)[first:last]
    latencies = []
    for entry in window:
        stamp = subscriber.received.get(round(entry.position.x * 1000.0))
        if entry.written is not None and stamp is not None:
            latencies.append((stamp / 1e9 - entry.written) * 1000.0)
    cpu = 100.0 * (cpu1 - cpu0) / (wall1 - wall0)
    latency = summary(latencies)
    return {
        'rate_hz': rate, 'duration_s': round(wall1 - wall0, 3), 'replies': len(window),
        'poses_matched': len(latencies), 'poses_missing': len(window) - len(latencies),
        'latency_ms': latency, 'driver_cpu_percent_of_one_core': round(cpu, 3),
        'load_average_1min': [round(load0, 2), round(load1, 2)], 'cpus': os.cpu_count(),
        'targets': {'latency_p99_ms': TARGET_P99_MS, 'cpu_percent': TARGET_CPU_PERCENT},
        'met': {'latency': latency['p99'] <= TARGET_P99_MS, 'cpu': cpu <= TARGET_CPU_PERCENT},
    }


def report(result: dict[str, object]) -> str:
    """The result of a measurement as a few lines of text, with the baseline if any."""
    latency = result['latency_ms']
    met = result['met']
    load = result['load_average_1min']
    lines = [
        f'nav200_driver at {result["rate_hz"]:g} Hz over {result["duration_s"]:g} s: '
        f'{result["poses_matched"]} of {result["replies"]} replies matched to a received pose'
        f' (load average {load[0]:g} -> {load[1]:g} on {result["cpus"]} CPUs)',
        f'  latency (last reply byte on the pty -> PoseStamped in another process): '
        f'p50 {latency["p50"]:.3f} ms, p99 {latency["p99"]:.3f} ms, max {latency["max"]:.3f} ms'
        f'  [target p99 <= {TARGET_P99_MS:g} ms: {"met" if met["latency"] else "MISSED"}]',
        f'  driver CPU: {result["driver_cpu_percent_of_one_core"]:.2f} % of one core'
        f'  [target <= {TARGET_CPU_PERCENT:g} %: {"met" if met["cpu"] else "MISSED"}]',
    ]
    baseline = result.get('baseline')
    if baseline:
        floor = baseline['latency_ms']
        lines.append(
            f'  baseline, bare rclpy publisher -> same subscriber ({baseline["matched"]} msgs): '
            f'p50 {floor["p50"]:.3f} ms, p99 {floor["p99"]:.3f} ms, max {floor["max"]:.3f} ms')
    return '\n'.join(lines)


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark, or a subscriber or publisher mode, and print its result."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--duration', type=float, default=30.0, help='measured seconds')
    parser.add_argument('--rate', type=float, default=10.0, help='driver poll rate (Hz)')
    parser.add_argument('--warmup', type=float, default=3.0, help='seconds before measuring')
    parser.add_argument('--json', action='store_true', help='print the result as JSON')
    parser.add_argument('--no-baseline', action='store_true',
                        help='skip the bare rclpy publisher baseline')
    parser.add_argument('--subscriber', metavar='TOPIC', help=argparse.SUPPRESS)
    parser.add_argument('--publisher', nargs=2, metavar=('TOPIC', 'RATE'),
                        help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.subscriber:
        return run_subscriber(args.subscriber)
    if args.publisher:
        return run_publisher(args.publisher[0], float(args.publisher[1]))
    # A domain of its own (like the tests), on this machine only.
    os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 100))
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    result = measure(args.duration, args.rate, args.warmup)
    if not args.no_baseline:
        result['baseline'] = measure_baseline(args.duration, args.rate, args.warmup)
    print(json.dumps(result, indent=2) if args.json else report(result))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
