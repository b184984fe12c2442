"""`bag_play` as a real process.

A recorded run played into a live `configuration_controller` gives back the recorded commands,
matched by stamp, to the last bit; bags written the way `ros2 bag record` writes them (MCAP and
sqlite3) play with their bytes, timing and QoS, with /clock; --rate, --start-offset, --loop
and --topics; bad bags fail in one line.
"""
from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
import shutil
import signal
import time

from bag_fixtures import NAMESPACE, read_bag, recorded_run, stamp_ns, write_drive_bag
from geometry_msgs.msg import PoseStamped
from process_harness import Processes, ros_args, run_main, run_tool
import pytest
from rclpy.qos import qos_profile_sensor_data, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from ros_harness import RosTestNode
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from forklift_nav.nodes.bag_play import main

FLOAT_PRECISION = 1e-12


@pytest.fixture(scope='module')
def ros() -> Iterator[RosTestNode]:
    node = RosTestNode('bag_play_test')
    yield node
    node.close()


class Received:
    """Raw messages of some topics with their arrival times; subscriptions go at teardown."""

    def __init__(self, ros: RosTestNode) -> None:
        self.ros = ros
        self.messages: dict[str, list[tuple[float, bytes]]] = {}
        self._subscriptions = []

    def listen(self, topic: str, msg_type: type, qos: QoSProfile) -> None:
        self.messages[topic] = []

        def on_message(data: bytes) -> None:
            self.messages[topic].append((time.monotonic(), data))
        self._subscriptions.append(self.ros.node.create_subscription(
            msg_type, topic, on_message, qos, raw=True))

    def close(self) -> None:
        for subscription in self._subscriptions:
            self.ros.node.destroy_subscription(subscription)


@pytest.fixture
def received(ros: RosTestNode) -> Iterator[Received]:
    listener = Received(ros)
    yield listener
    listener.close()


# --- into the live controller ------------------------------------------------------------

@pytest.mark.dds
def test_a_live_controller_fed_by_bag_play_gives_the_recorded_commands(
        tmp_path_factory, ros: RosTestNode, processes: Processes, received: Received) -> None:
    run = recorded_run(tmp_path_factory)
    bag = read_bag(run.bag)
    poses = [stamp_ns(deserialize_message(d, PoseStamped).header.stamp)
             for _, d in bag[f'{NAMESPACE}/pose']]
    recorded = {}
    for _, data in bag[f'{NAMESPACE}/drive_command']:
        msg = deserialize_message(data, JointState)
        recorded[stamp_ns(msg.header.stamp)] = (msg.velocity[1], msg.position[0])
    after_goal = [s for s in poses[run.goal_after:] if s in recorded]
    assert len(after_goal) > 60

    processes.start('configuration_controller', *ros_args(NAMESPACE))
    received.listen(f'{NAMESPACE}/drive_command', JointState, QoSProfile(depth=500))
    ros.spin_until(lambda: ros.node.count_publishers(f'{NAMESPACE}/drive_command') >= 1
                   and ros.node.count_subscribers(f'{NAMESPACE}/pose') >= 1,
                   'the controller', 30.0)
    player = processes.start('bag_play', str(run.bag), '--topics', f'{NAMESPACE}/pose',
                             f'{NAMESPACE}/drive_feedback', f'{NAMESPACE}/goal_pose',
                             '--wait-for-subscribers', '--rate', '2')
    assert ros.spin_until_exit(player, 60.0) == 0, player.output()

    live = {}

    def answered() -> bool:
        for _, data in received.messages[f'{NAMESPACE}/drive_command']:
            msg = deserialize_message(data, JointState)
            live.setdefault(stamp_ns(msg.header.stamp), (msg.velocity[1], msg.position[0]))
        received.messages[f'{NAMESPACE}/drive_command'].clear()
        return all(s in live for s in after_goal)
    ros.spin_until(answered, 'the controller to answer every pose after the goal', 10.0)
    matched = [s for s in recorded if s in live]
    assert len(matched) >= sum(s in recorded for s in poses) - 3   # every answer to a pose
    for stamp in matched:
        (w_live, d_live), (w_bag, d_bag) = live[stamp], recorded[stamp]
        assert abs(w_live - w_bag) <= FLOAT_PRECISION and abs(d_live - d_bag) <= FLOAT_PRECISION
    assert any(abs(w) > 0.5 for w, _ in recorded.values())     # it did drive


# --- bags as ros2 bag record writes them -------------------------------------------------

@pytest.mark.dds
@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_plays_a_bag_as_ros2_bag_record_writes_it(tmp_path: Path, ros: RosTestNode,
                                                  processes: Processes, received: Received,
                                                  storage: str) -> None:
    ns = f'/rb2_{storage}'
    drive = write_drive_bag(tmp_path / 'rosbag2_2026_12_14-10_00_00', storage, namespace=ns,
                            seconds=2.0, rosbag2_style=True)
    assert (drive.bag / f'{drive.bag.name}_0.{"mcap" if storage == "mcap" else "db3"}').exists()
    received.listen(f'{ns}/pose', PoseStamped, QoSProfile(
        depth=100, reliability=ReliabilityPolicy.BEST_EFFORT))
    received.listen(f'{ns}/goal_pose', PoseStamped, QoSProfile(depth=100))
    received.listen(f'{ns}/drive_command', JointState, QoSProfile(depth=100))
    received.listen('/clock', Clock, QoSProfile(
        depth=500, reliability=ReliabilityPolicy.BEST_EFFORT))
    player = processes.start('bag_play', str(drive.bag), '--wait-for-subscribers',
                             '--clock', '50', '--topics', f'{ns}/pose', f'{ns}/goal_pose',
                             f'{ns}/drive_command')

    def offers() -> dict[str, ReliabilityPolicy]:
        """What bag_play offers on the played topics (seen only while it runs)."""
        return {topic: info.qos_profile.reliability
                for topic in (f'{ns}/pose', f'{ns}/goal_pose')
                for info in ros.node.get_publishers_info_by_topic(topic)
                if info.node_name == 'bag_play'}
    offered = ros.spin_until(lambda: len(o := offers()) == 2 and o, "bag_play's publishers",
                             30.0)
    assert ros.spin_until_exit(player, 30.0) == 0, player.output()
    assert offered == {f'{ns}/pose': ReliabilityPolicy.BEST_EFFORT,
                       f'{ns}/goal_pose': ReliabilityPolicy.RELIABLE}

    expected: dict[str, list[tuple[int, bytes]]] = {}
    for topic, timestamp, data in drive.messages:
        expected.setdefault(topic, []).append((timestamp, data))
    ros.spin_until(lambda: len(received.messages[f'{ns}/drive_command'])
                   == len(expected[f'{ns}/drive_command']), 'every command', 5.0)
    for topic in (f'{ns}/goal_pose', f'{ns}/drive_command'):      # reliable: all, as recorded
        assert [d for _, d in received.messages[topic]] == [d for _, d in expected[topic]]
    poses = [d for _, d in received.messages[f'{ns}/pose']]       # best effort: in order
    wanted = [d for _, d in expected[f'{ns}/pose']]
    assert len(poses) >= len(wanted) - 2 and all(p in wanted for p in poses)
    assert [wanted.index(p) for p in poses] == sorted(wanted.index(p) for p in poses)
    # The bag's timing: the poses came 0.1 s apart, as they were recorded.
    arrivals = [t for t, _ in received.messages[f'{ns}/pose']]
    span = (expected[f'{ns}/pose'][-1][0] - expected[f'{ns}/pose'][0][0]) * 1e-9
    assert 0.9 * span <= arrivals[-1] - arrivals[0] <= span + 1.0
    # /clock: bag time, from before the first message to the last, at about 50 Hz.
    clocks = [stamp_ns(deserialize_message(d, Clock).clock)
              for _, d in received.messages['/clock']]
    assert clocks == sorted(clocks) and len(clocks) >= 0.5 * 50 * span
    assert drive.start_ns <= clocks[0] <= drive.start_ns + 200_000_000
    assert clocks[-1] <= drive.messages[-1][1]


@pytest.mark.dds
def test_rate_start_offset_loop_and_sigterm(tmp_path: Path, ros: RosTestNode,
                                            processes: Processes, received: Received) -> None:
    drive = write_drive_bag(tmp_path / 'short', namespace='/loop', seconds=1.0)
    later = [d for name, t, d in drive.messages
             if name == '/loop/drive_command' and t >= drive.start_ns + 500_000_000]
    received.listen('/loop/drive_command', JointState, QoSProfile(depth=100))
    received.listen('/loop/pose', PoseStamped, qos_profile_sensor_data)
    player = processes.start('bag_play', str(drive.bag), '--topics', 'drive_command',
                             '--rate', '4', '--start-offset', '0.5', '--loop',
                             '--wait-for-subscribers', *ros_args('/loop'))
    commands = received.messages['/loop/drive_command']
    ros.spin_until(lambda: len(commands) >= 3 * len(later), 'three loops', 30.0)

    assert player.stop(signal.SIGTERM) == 0, player.output()
    assert [d for _, d in commands[:3 * len(later)]] == 3 * later   # from the offset, looped
    assert received.messages['/loop/pose'] == []                    # --topics: only that one
    first_loop = [t for t, _ in commands[:len(later)]]
    mean_gap = (first_loop[-1] - first_loop[0]) / (len(later) - 1)
    assert mean_gap < 0.07             # the bag's 0.1 s, 4 times faster


# --- bad bags ----------------------------------------------------------------------------

@pytest.mark.parametrize('kind', ['missing', 'garbage', 'unclosed', 'not a bag',
                                  'bad rate', 'bad offset'])
def test_bad_bags_fail_in_one_line(tmp_path: Path, kind: str, capsys) -> None:
    bag = tmp_path / 'bag'
    args = [str(bag)]
    if kind != 'missing':
        write_drive_bag(bag, seconds=0.5)
    if kind == 'garbage':
        next(bag.glob('*.mcap')).write_bytes(b'\x89MCAP0\r\n' + b'\x00' * 64)
    elif kind == 'unclosed':
        (bag / 'metadata.yaml').unlink()
    elif kind == 'not a bag':
        shutil.rmtree(bag)
        bag.mkdir()
        (bag / 'notes.txt').write_text('hello')
    elif kind == 'bad rate':
        args += ['--rate', '0']
    elif kind == 'bad offset':
        args += ['--start-offset', '-2']
    assert run_main(main, args) == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and 'bag_play: error:' in err, err


@pytest.mark.dds
def test_unknown_topic_and_offset_past_the_end(tmp_path: Path) -> None:
    drive = write_drive_bag(tmp_path / 'bag', seconds=0.5)
    for args in (['--topics', '/no_such_topic'], ['--start-offset', '5']):
        done = run_tool('bag_play', str(drive.bag), *args)
        assert done.returncode == 2, done
        assert done.stderr.count('\n') == 1 and 'Traceback' not in done.stderr, done.stderr
