"""`bag_record` as a real process.

The live loop recorded with its types and QoS and nothing lost, a late publisher, namespaces,
SIGTERM and --duration, a SIGKILL that `--recover` repairs (both storages), and bad arguments
refused in one line.
"""
from __future__ import annotations

from collections.abc import Iterator
import contextlib
import os
from pathlib import Path
import re
import signal
import sqlite3
import subprocess
import time

from bag_fixtures import NAMESPACE, read_bag, recorded_run, stamp_ns
from geometry_msgs.msg import PoseStamped
from process_harness import Processes, ros_args, run_main, run_tool, tool
import pytest
from rclpy.duration import Duration
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message, serialize_message
from ros_harness import RosTestNode
from rosbags.rosbag2 import Reader
from sensor_msgs.msg import JointState
from waiting import pause, wait_until
import yaml

from forklift_nav.bags.recovery import _salvage_mcap
from forklift_nav.nodes.bag_record import main


@pytest.fixture(scope='module')
def ros() -> Iterator[RosTestNode]:
    node = RosTestNode('bag_record_test')
    yield node
    node.close()


def _metadata(bag: Path) -> dict:
    return yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']


def _counter(ros: RosTestNode, topic: str) -> tuple:
    """A reliable publisher whose messages carry their number in pose.position.x."""
    publisher = ros.node.create_publisher(PoseStamped, topic, QoSProfile(depth=100))

    def publish(seq: int) -> None:
        msg = PoseStamped()
        msg.header.frame_id = 'map'
        msg.header.stamp = ros.node.get_clock().now().to_msg()
        msg.pose.position.x = float(seq)
        publisher.publish(msg)
    return publisher, publish


def _numbers(bag: Path, topic: str) -> list[int]:
    return [int(deserialize_message(data, PoseStamped).pose.position.x)
            for _, data in read_bag(bag)[topic]]


# --- the live loop -----------------------------------------------------------------------

@pytest.mark.dds
def test_records_the_live_loop_with_types_and_qos(tmp_path_factory) -> None:
    run = recorded_run(tmp_path_factory)
    meta = _metadata(run.bag)
    assert meta['version'] == 9 and meta['storage_identifier'] == 'mcap'
    assert meta['relative_file_paths'] == ['drive.mcap']
    topics = {t['topic_metadata']['name']: t['topic_metadata']
              for t in meta['topics_with_message_count']}
    assert {name: t['type'] for name, t in topics.items()} == {
        f'{NAMESPACE}/pose': 'geometry_msgs/msg/PoseStamped',
        f'{NAMESPACE}/goal_pose': 'geometry_msgs/msg/PoseStamped',
        f'{NAMESPACE}/drive_command': 'sensor_msgs/msg/JointState',
        f'{NAMESPACE}/drive_feedback': 'sensor_msgs/msg/JointState',
        f'{NAMESPACE}/odom': 'nav_msgs/msg/Odometry',
        f'{NAMESPACE}/sim/true_pose': 'geometry_msgs/msg/PoseStamped',
        f'{NAMESPACE}/controller_status': 'diagnostic_msgs/msg/DiagnosticStatus',
        '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray'}   # no drive_feedback publisher
    # The offers as the graph reports them (history unknown, depth 0), one per publisher.
    (pose_qos,) = topics[f'{NAMESPACE}/pose']['offered_qos_profiles']
    (true_qos,) = topics[f'{NAMESPACE}/sim/true_pose']['offered_qos_profiles']
    assert pose_qos['reliability'] == 'reliable' and true_qos['reliability'] == 'best_effort'
    assert pose_qos['history'] == 'unknown' and true_qos['durability'] == 'volatile'
    assert pose_qos['deadline'] == {'sec': 9223372036, 'nsec': 854775807}
    assert all(t['type_description_hash'].startswith('RIHS01_') for t in topics.values())

    bag = read_bag(run.bag)
    poses = [deserialize_message(data, PoseStamped) for _, data in bag[f'{NAMESPACE}/pose']]
    # None lost once discovery had settled (the first pose may go before the recorder's
    # side of the match), in order.
    stamps = [stamp_ns(p.header.stamp) for p in poses]
    assert stamps == run.published[-len(stamps):] and len(stamps) >= len(run.published) - 3
    commands = {}
    for _, data in bag[f'{NAMESPACE}/drive_command']:
        msg = deserialize_message(data, JointState)
        commands[stamp_ns(msg.header.stamp)] = (msg.velocity[1], msg.position[0])
    answered = {s: c for s, c in run.commands.items() if s in set(stamps)}
    assert {s: c for s, c in commands.items() if s in answered} == answered
    # Every pose answered from the first answer on. Before it, discovery may still be matching
    # the controller's side of pose and drive_command (its first 4 poses once in CI): the
    # graph counts seen from here say only that this side has matched.
    first = next(i for i, s in enumerate(stamps) if s in answered)
    assert first < 10 and len(answered) >= len(stamps) - first - 1
    # Bag timestamps are the receive times: just after each pose's stamp.
    for (received, _), pose in zip(bag[f'{NAMESPACE}/pose'], poses, strict=True):
        assert 0 <= received - stamp_ns(pose.header.stamp) < 10**9
    # rclpy's and rosbags' CDR are the same bytes.
    _, raw = bag[f'{NAMESPACE}/pose'][0]
    assert bytes(serialize_message(deserialize_message(raw, PoseStamped))) == raw
    assert 'bag_record: wrote' in run.recorder_output


# --- SIGKILL and --recover ---------------------------------------------------------------

def _on_disk(bag: Path, storage: str) -> int:
    """How many messages a killed recorder would leave, read beside the live writer."""
    try:
        if storage == 'mcap':
            return sum(isinstance(found, tuple)
                       for found in _salvage_mcap(next(bag.glob('*.mcap'))))
        db = next(bag.glob('*.db3'))
        with contextlib.closing(sqlite3.connect(f'file:{db}?mode=ro', uri=True)) as conn:
            return conn.execute('SELECT count(*) FROM messages').fetchone()[0]
    except (StopIteration, sqlite3.Error):
        return 0


@pytest.mark.dds
@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_sigkill_leaves_a_bag_that_recover_rebuilds(tmp_path: Path, ros: RosTestNode,
                                                    processes: Processes,
                                                    storage: str) -> None:
    bag = tmp_path / 'killed'
    # A topic of its own: a killed recorder's subscription stays in the graph for a while.
    namespace = f'/kill_{storage}'
    recorder = processes.start('bag_record', '-o', str(bag), '--storage', storage,
                               '--topics', 'counter', *ros_args(namespace))
    publisher, publish = _counter(ros, f'{namespace}/counter')
    ros.spin_until(lambda: publisher.get_subscription_count() >= 1, 'the recorder', 30.0)
    sent: list[float] = []                  # when each number went out

    def publish_next() -> None:
        publish(len(sent))
        sent.append(time.monotonic())
        pause()
    # Publishing goes on while it flushes.
    wait_until(lambda: len(sent) >= 150 and _on_disk(bag, storage) >= 100,
               'the recorder to have 100 messages on disk', 30.0, publish_next)
    recorder.stop(signal.SIGKILL)
    killed_at = time.monotonic()
    assert not (bag / 'metadata.yaml').exists()

    played = run_tool('bag_play', str(bag))
    assert played.returncode == 2 and 'bag_record --recover' in played.stderr
    recovered = run_tool('bag_record', '--recover', str(bag))
    assert recovered.returncode == 0, recovered.stderr
    assert 'recovered' in recovered.stdout

    numbers = _numbers(bag, f'{namespace}/counter')
    # From the first it received (discovery may have taken the first ones: publisher and
    # subscriber do not match at the same instant), none lost or doubled, up to at most a
    # moment before the kill.
    first = numbers[0]
    assert numbers == list(range(first, first + len(numbers)))
    assert len(numbers) >= 100
    assert first + len(numbers) >= sum(1 for t in sent if t < killed_at - 1.0)
    meta = _metadata(bag)
    assert meta['message_count'] == len(numbers) and meta['storage_identifier'] == storage
    (topic,) = meta['topics_with_message_count']
    assert topic['topic_metadata']['offered_qos_profiles'][0]['reliability'] == 'reliable'
    assert sorted(p.name for p in bag.iterdir()) == sorted(
        ['metadata.yaml', f'killed.{"mcap" if storage == "mcap" else "db3"}'])
    with Reader(bag) as reader:                    # and a second reader agrees
        assert reader.message_count == len(numbers)
    again = run_tool('bag_record', '--recover', str(bag))
    assert again.returncode == 2 and 'nothing to recover' in again.stderr


# --- late publishers, namespaces, SIGTERM, --duration ------------------------------------

@pytest.mark.dds
def test_a_late_publisher_is_recorded_and_sigterm_keeps_everything(
        tmp_path: Path, ros: RosTestNode, processes: Processes) -> None:
    bag = tmp_path / 'late'
    recorder = processes.start('bag_record', '-o', str(bag), '--storage', 'sqlite3',
                               '--topics', 'late', '/never', *ros_args('/ns2'))
    ros.spin_until(lambda: ('bag_record', '/ns2') in ros.node.get_node_names_and_namespaces(),
                   'the recorder node', 30.0)
    publisher, publish = _counter(ros, '/ns2/late')          # only now
    ros.spin_until(lambda: publisher.get_subscription_count() >= 1,
                   'the recorder to subscribe to the new topic', 30.0)

    for seq in range(60):
        publish(seq)
    assert publisher.wait_for_all_acked(Duration(seconds=10.0))   # the recorder has them all
    assert recorder.stop(signal.SIGTERM) == 0, recorder.output()
    assert list(read_bag(bag)) == ['/ns2/late']                   # /never had no publisher
    assert _numbers(bag, '/ns2/late') == list(range(60))
    assert sorted(p.name for p in bag.iterdir()) == ['late.db3', 'metadata.yaml']


@pytest.mark.dds
def test_duration_ends_the_recording(tmp_path: Path, processes: Processes) -> None:
    bag = tmp_path / 'short'
    recorder = processes.start('bag_record', '-o', str(bag), '--duration', '1.0',
                               '--topics', 'nobody_publishes_this')
    assert recorder.wait(timeout=30.0) == 0, recorder.output()
    with Reader(bag) as reader:
        assert reader.message_count == 0 and reader.connections == []


# --- bad arguments -----------------------------------------------------------------------

@pytest.mark.parametrize('args', [['-o', '{existing}'], ['--storage', 'rosbag1'],
                                  ['--duration', '-1'], ['--topics', 'no spaces'],
                                  ['--recover', '{missing}'], ['--recover', '{existing}']])
def test_bad_arguments_fail_in_one_line(tmp_path: Path, args: list[str], capsys) -> None:
    (tmp_path / 'existing').mkdir()
    args = [a.format(existing=tmp_path / 'existing', missing=tmp_path / 'missing')
            for a in args]
    assert run_main(main, args) == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and 'error:' in err, err


# --- --recover streams: memory does not grow with the bag --------------------------------

def _killed_bag(path: Path, storage: str, messages: int, size: int = 4096) -> Path:
    """A bag as a killed recorder leaves it: no metadata.yaml, the storage file cut short."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import get_typestore, Stores

    plugin = StoragePlugin.MCAP if storage == 'mcap' else StoragePlugin.SQLITE3
    payload = bytes(range(256)) * (size // 256)
    with Writer(path, version=9, storage_plugin=plugin) as writer:
        connection = writer.add_connection('/big', 'std_msgs/msg/String',
                                           typestore=get_typestore(Stores.ROS2_JAZZY))
        for k in range(messages):
            writer.write(connection, 1_000_000 * (k + 1), payload)
    (path / 'metadata.yaml').unlink()
    if storage == 'mcap':      # the footer, the index and the end of the last chunk are lost
        mcap = next(path.glob('*.mcap'))
        with mcap.open('r+b') as f:
            f.truncate(mcap.stat().st_size * 9 // 10)
    return path


def _recover_peak_rss(bag: Path) -> tuple[int, str]:
    """Peak resident memory [bytes] of `bag_record --recover BAG`, and what it printed."""
    with subprocess.Popen([tool('bag_record'), '--recover', str(bag)], stdout=subprocess.PIPE,
                          stderr=subprocess.STDOUT, text=True) as proc:
        out = proc.stdout.read()
        _, status, usage = os.wait4(proc.pid, 0)
        proc.returncode = os.waitstatus_to_exitcode(status)
    assert proc.returncode == 0, out
    return usage.ru_maxrss * 1024, out


@pytest.mark.slow
@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_recover_streams_a_big_bag(tmp_path: Path, storage: str) -> None:
    small = _killed_bag(tmp_path / 'small', storage, 100)
    big = _killed_bag(tmp_path / 'big', storage, 20_000)       # 80 MB of messages
    stored = sum(f.stat().st_size for f in big.iterdir())
    assert stored > 60e6
    small_rss, _ = _recover_peak_rss(small)
    big_rss, out = _recover_peak_rss(big)
    recovered = int(re.search(r'\): (\d+) messages on', out).group(1))
    assert recovered > 0.85 * 20_000 if storage == 'mcap' else recovered == 20_000
    with Reader(big) as reader:
        assert reader.message_count == recovered
    # Reading the file whole, as before, took more than the file's size on top.
    assert big_rss - small_rss < 0.25 * stored, (small_rss, big_rss, stored)
