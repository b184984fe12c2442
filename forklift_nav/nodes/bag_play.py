"""`bag_play`: a rosbag2's messages published on their topics, with their timing.

    bag_play BAG [--rate R] [--loop] [--topics T ...] [--start-offset S] [--clock [HZ]]
        [--wait-for-subscribers] [--ros-args ...]

Publishes a rosbag2's messages on their topics with the original timing, where there is no
`ros2 bag play`; e.g. a recorded NAV200 `pose` stream into a live `configuration_controller`:

- Timing follows the bag's per-message timestamps (the receive times when it was recorded,
  not `header.stamp`), divided by `--rate`; late messages do not delay the ones after them.
- Each topic is published with the QoS its recorded publishers offered, chosen as rosbag2's
  player does (all offers alike: that one with keep-last 10; none or mixed: reliable,
  volatile, keep-last 10), so a best-effort sensor topic stays best effort.
- The bytes are published as recorded (no decoding): CDR is the same in rclpy and rosbags.
- `--clock [HZ]` also publishes `/clock` (default 40 Hz) with the bag time, for nodes with
  `use_sim_time:=true`; it starts before the first message.
- As with `ros2 bag play`, a subscriber that is not matched yet misses the first messages;
  `--wait-for-subscribers` waits (up to 30 s) until every played topic has one.
- Bag topic names are absolute; `--topics` names resolve under the node's namespace and
  `--ros-args -r /truck1/pose:=/truck2/pose` plays a topic under another name.

Bags written by `ros2 bag record` (MCAP or sqlite3) play as well as those of `bag_record`.
Exit codes: 0 done (or stopped with Ctrl-C/SIGTERM), 2 bad arguments or an unusable bag.
"""
from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path
import signal
import sys
import time

import rclpy
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rclpy.time import Time
from rosbags.interfaces import Connection
from rosbags.rosbag2 import Reader
from rosgraph_msgs.msg import Clock

from forklift_nav.bags import BagError, message_class, open_bag, playback_qos, read_messages
from forklift_nav.ros.node_main import init, split_ros_args
from forklift_nav.ros.qos import to_ros_qos
from forklift_nav.tools.cli import not_negative, OneLineParser, positive

CLOCK_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)  # rclcpp ClockQoS
DEFAULT_CLOCK_HZ = 40.0      # ros2 bag play --clock without a rate
WAIT_TIMEOUT = 30.0          # [s] --wait-for-subscribers
LINGER = 0.2                 # [s] after the last message, for best-effort subscribers
ACK_TIMEOUT = 2.0            # [s] for reliable subscribers to confirm the last messages


class Player:
    """Publishers for the chosen topics of an open bag, and the timed loop that feeds them."""

    def __init__(self, node: Node, reader: Reader, topics: Sequence[str] | None,
                 rate: float = 1.0, clock_hz: float | None = None,
                 start_offset: float = 0.0) -> None:
        self.node = node
        self.reader = reader
        self.rate = rate
        self.clock_period = None if clock_hz is None else 1.0 / clock_hz
        self.start = reader.start_time + round(start_offset * 1e9)
        if reader.message_count and self.start >= reader.end_time:
            raise BagError(f'--start-offset {start_offset:g} s is past the end of the bag '
                           f'({reader.duration * 1e-9:.3f} s long)')
        self.connections = self._choose(topics)
        self.publishers: dict[str, Publisher] = {}
        for topic, group in self._by_topic().items():
            offered = [q for c in group for q in c.ext.offered_qos_profiles]
            self.publishers[topic] = node.create_publisher(
                message_class(group[0].msgtype), topic, to_ros_qos(playback_qos(offered)))
        self._clock_pub = (node.create_publisher(Clock, '/clock', CLOCK_QOS)
                           if clock_hz is not None else None)
        self.published = 0

    def _choose(self, topics: Sequence[str] | None) -> list[Connection]:
        """The bag's connections to play: the named topics, or every playable one."""
        available = {c.topic for c in self.reader.connections}
        if topics:
            wanted = {self.node.resolve_topic_name(t, only_expand=True) for t in topics}
            if missing := sorted(wanted - available):
                raise BagError(f"{self.reader.path} has no topic {', '.join(missing)} "
                               f"(it has {', '.join(sorted(available))})")
            chosen = [c for c in self.reader.connections if c.topic in wanted]
            for conn in chosen:
                message_class(conn.msgtype)       # a named topic must be playable
            return chosen
        chosen = []
        for conn in self.reader.connections:
            try:
                message_class(conn.msgtype)
            except BagError as exc:
                self.node.get_logger().warning(f'not playing {conn.topic}: {exc}')
                continue
            chosen.append(conn)
        if not chosen:
            raise BagError(f'{self.reader.path}: no topic of the bag can be played')
        return chosen

    def _by_topic(self) -> dict[str, list[Connection]]:
        groups: dict[str, list[Connection]] = {}
        for conn in self.connections:
            group = groups.setdefault(conn.topic, [])
            if group and group[0].msgtype != conn.msgtype:
                self.node.get_logger().warning(
                    f'{conn.topic} has a second type {conn.msgtype} in the bag; playing '
                    f'{group[0].msgtype} only')
                continue
            group.append(conn)
        self.connections = [c for group in groups.values() for c in group]
        return groups

    def wait_for_subscribers(self, timeout: float = WAIT_TIMEOUT) -> None:
        """Wait until every played topic has a matched subscription (or `timeout`)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if all(p.get_subscription_count() > 0 for p in self.publishers.values()):
                return
            time.sleep(0.02)
        lonely = [t for t, p in self.publishers.items() if p.get_subscription_count() == 0]
        self.node.get_logger().warning(f"no subscriber on {', '.join(lonely)} after "
                                       f'{timeout:g} s; playing anyway')

    def play_once(self) -> int:
        """Publish the bag once, in time order, with its timing divided by the rate.

        Returns how many messages that was.
        """
        before = self.published
        wall0 = time.monotonic()
        next_clock = 0.0               # wall seconds after wall0 of the next /clock
        for conn, stamp, data in read_messages(self.reader, self.connections, self.start):
            due = (stamp - self.start) * 1e-9 / self.rate
            while True:
                now = time.monotonic() - wall0
                if self._clock_pub is not None and next_clock <= min(due, now):
                    self._publish_clock(self.start + round(next_clock * self.rate * 1e9))
                    next_clock += self.clock_period
                    continue
                if now >= due:
                    break
                wake = due if self._clock_pub is None else min(due, next_clock)
                time.sleep(wake - now)
            self.publishers[conn.topic].publish(data)
            self.published += 1
        return self.published - before

    def _publish_clock(self, stamp_ns: int) -> None:
        self._clock_pub.publish(Clock(clock=Time(nanoseconds=stamp_ns).to_msg()))

    def wait_for_acks(self, timeout: float = ACK_TIMEOUT) -> None:
        """Give reliable subscribers time to confirm the last messages before exiting.

        Best-effort subscribers (a controller's sensor-data `pose`) confirm nothing, and with
        Fast DDS's asynchronous publishing the last message can still be queued when the
        participant goes: a short linger lets it leave.
        """
        deadline = time.monotonic() + timeout
        for publisher in self.publishers.values():
            left = max(0.0, deadline - time.monotonic())
            publisher.wait_for_all_acked(Duration(nanoseconds=round(left * 1e9)))
        time.sleep(LINGER)


# --- command line ------------------------------------------------------------------------

def build_parser() -> argparse.ArgumentParser:
    """The command line of `bag_play` (ROS arguments go after `--ros-args`)."""
    parser = OneLineParser(prog='bag_play', epilog='ROS arguments go last: --ros-args ...',
                     description="Publish a rosbag2's messages on their topics with the "
                                 'original timing (what ros2 bag play does).')
    parser.add_argument('bag', type=Path, help='bag directory (or one .mcap/.db3 file)')
    parser.add_argument('-r', '--rate', type=positive, default=1.0,
                        help='playback speed factor (default 1)')
    parser.add_argument('-l', '--loop', action='store_true', help='play again and again')
    parser.add_argument('--topics', nargs='+', metavar='T', help='play only these topics')
    parser.add_argument('--start-offset', type=not_negative, default=0.0, metavar='S',
                        help='start S seconds into the bag')
    parser.add_argument('--clock', type=positive, nargs='?', const=DEFAULT_CLOCK_HZ,
                        metavar='HZ', help='publish /clock from the bag time '
                                           f'(default {DEFAULT_CLOCK_HZ:g} Hz)')
    parser.add_argument('--wait-for-subscribers', action='store_true',
                        help='start once every played topic has a subscriber')
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of `ros2 run forklift_nav bag_play`."""
    mine, ros_args = split_ros_args(argv)
    args = build_parser().parse_args(mine)
    try:
        reader = open_bag(args.bag)
    except BagError as exc:
        print(f'bag_play: error: {exc}', file=sys.stderr)
        return 2
    # Ctrl-C and SIGTERM stop the loop below; the context stays up until we are done.
    init(['bag_play', *ros_args], signal_handler_options=SignalHandlerOptions.NO)
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, signal.default_int_handler)
    node = rclpy.create_node('bag_play')
    player = None
    try:
        player = Player(node, reader, args.topics, args.rate, args.clock, args.start_offset)
        if args.wait_for_subscribers:
            player.wait_for_subscribers()
        while player.play_once() and args.loop:
            pass                  # --loop: again, unless there was nothing to play
        player.wait_for_acks()
    except BagError as exc:
        print(f'bag_play: error: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        reader.close()
    print(f'bag_play: published {player.published if player else 0} messages', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
