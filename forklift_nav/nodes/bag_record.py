"""`bag_record [-o DIR] [--topics T ...] [--storage mcap|sqlite3] [--duration S] [--ros-args ...]`.

Records topics into a new rosbag2 directory that `ros2 bag play` reads (metadata version 9,
MCAP by default, Jazzy type definitions), where there is no `ros2 bag record`:

- Topics are named as for any node: relative names resolve under the node's namespace
  (`--ros-args -r __ns:=/truck1` records `/truck1/pose`), remaps apply. The default set is
  the truck's: pose, goal_pose, drive_command, drive_feedback, odom, sim/true_pose,
  controller_status and /diagnostics.
- A topic is subscribed once a publisher of it is in the graph (so a late node is recorded
  from when it starts), with its type from the graph, and recorded with the QoS profiles its
  publishers offer, so that a player can offer the same. The subscription is best effort
  unless every publisher is reliable, as rosbag2's recorder does.
- Messages are the serialized bytes, stamped with the node clock when they arrive
  (`use_sim_time:=true` gives /clock time); a writer thread puts them in the bag, so the
  executor only queues.
- Ctrl-C, SIGTERM or `--duration` end it cleanly: everything received is written (on a
  signal also what DDS holds but has not handed over yet) and the bag closed.
- After a SIGKILL (or a crash) the bag holds everything received up to about 0.2 s before
  (the writer flushes that often; no fsync, so a power cut can lose what the OS had not yet
  written), but it has no metadata.yaml: `bag_record --recover DIR` rebuilds it.

Exit codes: 0 done, 1 writing failed, 2 bad arguments or an unusable bag.
"""
from __future__ import annotations

import argparse
from collections.abc import Callable, Sequence
import contextlib
from datetime import datetime
from pathlib import Path
import shutil
import sys
import time

from rclpy.exceptions import InvalidTopicNameException
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.validate_topic_name import validate_topic_name

from forklift_nav.bags import (
    BagError,
    BagWriter,
    message_class,
    recover,
    request_qos,
    STORAGES,
    WriterStats,
)
from forklift_nav.ros.node_main import run_node, split_ros_args
from forklift_nav.ros.qos import to_bag_qos, to_ros_qos
from forklift_nav.tools.cli import OneLineParser, positive

DEFAULT_TOPICS = ('pose', 'goal_pose', 'drive_command', 'drive_feedback', 'odom', 'sim/true_pose',
                  'controller_status', '/diagnostics')
DEPTH = 100          # subscription history: 1 s of a 100 Hz topic if the executor stalls
POLL_PERIOD = 0.1    # [s] graph polling for topics not yet recorded, as rosbag2's default
DRAIN_TIMEOUT = 5.0  # [s] at most, to take what has arrived when told to stop


class Recorder(Node):
    """Subscribes raw to the wanted topics as their publishers appear; queues what arrives."""

    def __init__(self, writer: BagWriter, topics: Sequence[str],
                 duration: float | None = None) -> None:
        super().__init__('bag_record')
        self.writer = writer
        self.stats: WriterStats | None = None
        self.failure = ''
        self._clock = self.get_clock()
        self.received = 0
        self._pending = list(dict.fromkeys(self.resolve_topic_name(t) for t in topics))
        self._warned: set[str] = set()
        self._subscriptions_made = []
        self._end = None if duration is None else time.monotonic() + duration
        self._timer = self.create_timer(POLL_PERIOD, self._tick)
        self.get_logger().info(f"recording {', '.join(self._pending)} into {writer.path} "
                               f'({writer.storage})')

    def _tick(self) -> None:
        if self.writer.error:
            self.failure = self.writer.error
            self.get_logger().error(self.failure)
            self._stop()
        elif self._end is not None and time.monotonic() >= self._end:
            self.get_logger().info('duration reached')
            self._stop()
        elif self._pending:
            self._discover()

    def _stop(self) -> None:
        # Ends rclpy.spin in run_node, which then closes the bag through `finish`.
        self.context.try_shutdown()

    def _warn_once(self, topic: str, text: str) -> None:
        if topic not in self._warned:
            self._warned.add(topic)
            self.get_logger().warning(text)

    def _discover(self) -> None:
        types = dict(self.get_topic_names_and_types())
        for name in list(self._pending):
            publishers = self.get_publishers_info_by_topic(name) if name in types else []
            if not publishers:
                continue            # the offered QoS is only known from a publisher
            if len(types[name]) != 1:
                self._warn_once(name, f'{name} has several types {types[name]}; waiting '
                                      'for one')
                continue
            msgtype = types[name][0]
            offered = [to_bag_qos(p.qos_profile) for p in publishers]
            try:
                msg_class = message_class(msgtype)
                topic_id = self.writer.add_topic(name, msgtype, offered)
            except BagError as exc:
                self._pending.remove(name)
                self.get_logger().error(f'not recording {name}: {exc}')
                continue
            qos = to_ros_qos(request_qos(offered, DEPTH))
            self._subscriptions_made.append(self.create_subscription(
                msg_class, name, self._callback(topic_id), qos, raw=True))
            self._pending.remove(name)
            self.get_logger().info(
                f'recording {name} ({msgtype}, {len(publishers)} publisher(s), '
                f'{qos.reliability.name.lower()})')

    def _callback(self, topic_id: int) -> Callable[[bytes], None]:
        now, write = self._clock.now, self.writer.write

        def on_message(data: bytes) -> None:
            write(topic_id, now().nanoseconds, data)
            self.received += 1
        return on_message

    def _drain(self) -> None:
        """Take what DDS has received but the executor has not handed over yet."""
        executor = SingleThreadedExecutor(context=self.context)
        executor.add_node(self)
        deadline = time.monotonic() + DRAIN_TIMEOUT
        try:
            while time.monotonic() < deadline:
                before = self.received
                executor.spin_once(timeout_sec=0.05)
                if self.received == before:
                    break
        finally:
            executor.remove_node(self)
            executor.shutdown()

    def finish(self) -> None:
        """Last words: take what has arrived, write what is queued and close the bag."""
        self.destroy_timer(self._timer)   # so that only messages wake the drain
        if self.context.ok():             # Ctrl-C or SIGTERM; not after --duration
            self._drain()
        for subscription in self._subscriptions_made:
            self.destroy_subscription(subscription)
        try:
            self.stats = self.writer.close()
        except BagError as exc:
            self.failure = str(exc)


# --- command line ------------------------------------------------------------------------

def build_parser() -> argparse.ArgumentParser:
    """The command line of `bag_record` (ROS arguments go after `--ros-args`)."""
    parser = OneLineParser(prog='bag_record', epilog='ROS arguments go last: --ros-args ...',
                     description='Record topics into a new rosbag2 (what ros2 bag record '
                                 'does), or rebuild one whose recorder was killed.')
    parser.add_argument('-o', '--output', type=Path, metavar='DIR',
                        help='new bag directory (default rosbag2_<date>-<time>)')
    parser.add_argument('--topics', nargs='+', metavar='T', default=list(DEFAULT_TOPICS),
                        help=f"topics to record (default: {' '.join(DEFAULT_TOPICS)})")
    parser.add_argument('--storage', choices=list(STORAGES), default='mcap')
    parser.add_argument('--duration', type=positive, metavar='S',
                        help='stop after S seconds')
    parser.add_argument('--recover', type=Path, metavar='DIR',
                        help='rebuild the bag DIR whose recorder was killed, and exit')
    return parser


def _recover(path: Path) -> int:
    try:
        result = recover(path)
    except BagError as exc:
        print(f'bag_record: error: {exc}', file=sys.stderr)
        return 2
    total = sum(result.messages.values())
    print(f'bag_record: recovered {path} ({result.storage}): {total} messages on '
          f'{len(result.messages)} topics', flush=True)
    for topic in result.skipped:
        print(f'bag_record: left out {topic}: its type is unknown', file=sys.stderr)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of `ros2 run forklift_nav bag_record`."""
    mine, ros_args = split_ros_args(argv)
    args = build_parser().parse_args(mine)
    if args.recover is not None:
        return _recover(args.recover)
    output = args.output or Path(datetime.now().strftime('rosbag2_%Y_%m_%d-%H_%M_%S'))
    try:
        for topic in args.topics:
            validate_topic_name(topic)
    except InvalidTopicNameException as exc:
        print(f'bag_record: error: {str(exc).splitlines()[0]} {topic!r}', file=sys.stderr)
        return 2
    try:
        writer = BagWriter(output, args.storage)
    except BagError as exc:
        print(f'bag_record: error: {exc}', file=sys.stderr)
        return 2
    nodes: list[Recorder] = []

    def make_node() -> Recorder:
        nodes.append(Recorder(writer, args.topics, args.duration))
        return nodes[-1]
    try:
        run_node(make_node, ['bag_record', *ros_args], Recorder.finish)
    except SystemExit:             # rcl refused the ROS arguments: no bag, not an empty one
        with contextlib.suppress(BagError):
            writer.close()
        shutil.rmtree(output, ignore_errors=True)
        raise
    finally:
        if not writer.closed:      # the node could not be made: still close the bag
            with contextlib.suppress(BagError):
                writer.close()
    recorder = nodes[0] if nodes else None
    if recorder is None or recorder.failure or recorder.stats is None:
        why = recorder.failure if recorder is not None else 'the node did not start'
        print(f'bag_record: error: {why}', file=sys.stderr)
        return 1
    counts = recorder.stats.messages
    print(f'bag_record: wrote {sum(counts.values())} messages to {output} '
          f'(max backlog {recorder.stats.max_backlog}): '
          + ', '.join(f'{topic} {n}' for topic, n in counts.items()), flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
