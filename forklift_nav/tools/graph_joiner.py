"""A participant that joins the graph and leaves it again, with a reader on every topic.

`python -m forklift_nav.tools.graph_joiner NAMESPACE --period 2 --duration 10` does what rviz2
or `ros2 bag record -a` does to a running truck, again and again: every `period` seconds a new
DDS participant (its own rclpy context) comes up, subscribes to every topic it can see in
NAMESPACE and /diagnostics, with each topic's publisher's reliability, stays for half the
period and leaves. It runs on the discovery range the graph was asked for
(`ROS_AUTOMATIC_DISCOVERY_RANGE`) without the package's Fast DDS profile: a stranger to the
truck, as rviz2 is, with rmw's own transports. The `join` drill (`forklift_nav.tools.drill`) and
`benchmarks/graph_latency.py --join` start it. Ctrl-C or SIGTERM ends it at once.
"""
from __future__ import annotations

import argparse
from collections.abc import Sequence
import importlib
import os
import signal
import subprocess
import sys
import threading
import time

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy

from forklift_nav.ros.transport import PROFILE_VARIABLES, RANGE

__all__ = ['busy_loops', 'main', 'start', 'stranger_environment']
_QUIET = {'stdout': subprocess.DEVNULL, 'stderr': subprocess.DEVNULL}


def stranger_environment(environ: dict[str, str], wanted_range: str) -> dict[str, str]:
    """The environment of a participant that is not ours: rmw's own transport, `wanted_range`."""
    env = {k: v for k, v in environ.items() if k not in PROFILE_VARIABLES}
    if wanted_range:
        env[RANGE] = wanted_range
    else:
        env.pop(RANGE, None)
    return env


def start(namespace: str, period: float, wanted_range: str) -> subprocess.Popen:
    """This joiner as a process, on `wanted_range` and rmw's transports, until it is stopped."""
    return subprocess.Popen([sys.executable, '-m', 'forklift_nav.tools.graph_joiner',
                             namespace, '--period', str(period), '--duration', '86400'],
                            env=stranger_environment(dict(os.environ), wanted_range), **_QUIET)


def busy_loops(count: int) -> list[subprocess.Popen]:
    """`count` processes that spin a core each (a CPU load beside the graph)."""
    return [subprocess.Popen([sys.executable, '-c', 'while True: pass'], **_QUIET)
            for _ in range(count)]


def message_type(name: str) -> type:
    """The class of a type name as the graph gives it, 'geometry_msgs/msg/PoseStamped'."""
    package, kind, cls = name.split('/')
    return getattr(importlib.import_module(f'{package}.{kind}'), cls)


def _join_once(namespace: str, stay: float, stop: threading.Event) -> int:
    """One participant: up, a reader on every topic seen, `stay` seconds, down; topics read."""
    context = Context()
    rclpy.init(context=context, args=['graph_joiner'])
    node = rclpy.create_node('graph_joiner', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        deadline = time.monotonic() + stay
        prefix = namespace.rstrip('/') + '/'
        subscribed: set[str] = set()
        while time.monotonic() < deadline and not stop.is_set():
            for topic, types in node.get_topic_names_and_types():
                if topic in subscribed or not (topic.startswith(prefix)
                                               or topic == '/diagnostics'):
                    continue
                offered = node.get_publishers_info_by_topic(topic)
                reliable = any(info.qos_profile.reliability == ReliabilityPolicy.RELIABLE
                               for info in offered)
                qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE if reliable
                                 else ReliabilityPolicy.BEST_EFFORT)
                node.create_subscription(message_type(types[0]), topic, lambda _m: None, qos)
                subscribed.add(topic)
            executor.spin_once(timeout_sec=0.05)
        return len(subscribed)
    finally:
        executor.shutdown()
        node.destroy_node()
        context.shutdown()


def main(argv: Sequence[str] | None = None) -> int:
    """Join and leave every `--period` seconds for `--duration` seconds."""
    parser = argparse.ArgumentParser(prog='graph_joiner', description=__doc__.splitlines()[0])
    parser.add_argument('namespace', help='the truck graph\'s namespace, e.g. /truck1 or /')
    parser.add_argument('--period', type=float, default=2.0, help='s between joins')
    parser.add_argument('--duration', type=float, default=10.0, help='s in all')
    args = parser.parse_args(argv)
    if not (args.period > 0.0 and args.duration > 0.0):
        parser.error('--period and --duration must be > 0')
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    end = time.monotonic() + args.duration
    joins = 0
    while time.monotonic() < end and not stop.is_set():
        started = time.monotonic()
        topics = _join_once(args.namespace, 0.5 * args.period, stop)
        joins += 1
        print(f'graph_joiner: join {joins}: read {topics} topics', flush=True)
        stop.wait(max(0.0, started + args.period - time.monotonic()))
    print(f'graph_joiner: {joins} joins ({os.getpid()})', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
