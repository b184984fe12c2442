"""Bags for the bag tools' tests, and the live run they record.

- `write_drive_bag`: a drive of the simulated truck under `Supervisor`, written with rosbags
  the way `ros2 bag record` writes it (QoS offers as the graph reports them, receive-time
  timestamps, optionally rosbag2's file naming and metadata fields). No DDS.
- `recorded_run`: the real `configuration_controller` process driving a simulated truck (a
  node in this process integrating `forklift_nav.sim.plant.Truck` with the drive_command it gets,
  10 Hz poses), recorded by the real `bag_record`. Recorded once per pytest process.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
import math
from pathlib import Path
from typing import Any

from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from process_harness import Processes, ros_args
import pytest
from rclpy.duration import Duration
from rclpy.qos import qos_profile_sensor_data, qos_profile_system_default, QoSProfile
from ros_harness import RosTestNode
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
)
from rosbags.rosbag2 import StoragePlugin, Writer
from sensor_msgs.msg import JointState
import yaml

from forklift_nav.bags import TYPESTORE
from forklift_nav.bags.qos import INFINITE
from forklift_nav.core.drive_joints import DriveJoints, DriveState
from forklift_nav.core.geometry import quaternion_to_yaw, yaw_to_quaternion
from forklift_nav.core.parameters import CONTROLLER
from forklift_nav.core.supervisor import Supervisor
from forklift_nav.params.params_file import node_params
from forklift_nav.ros.messages import drive_feedback_message
from forklift_nav.sim.closed_loop import ClosedLoop, SupervisorBrain
from forklift_nav.sim.plant import PlantParams, Truck

NAMESPACE = '/truck1'
GOAL = (1.5, 0.3, 0.2)
T = TYPESTORE.types


def stamp_ns(stamp: Any) -> int:
    """A builtin_interfaces/Time (rclpy or rosbags) in ns."""
    return stamp.sec * 10**9 + stamp.nanosec


# --- the simulated truck the live controller drives --------------------------------------

class SimTruck:
    """The plant behind `configuration_controller`, with the NAV200's poses.

    It integrates a `Truck` for 0.1 s with the latest drive_command and publishes the PLC's
    `drive_feedback` (as the bridge, stamped now), the NAV200 pose (system-default QoS, as the
    driver) and the true pose (sensor-data QoS). After the
    tenth pose it sends the goal, once the command answering that pose is in, so that the goal
    lies between two poses.
    """

    def __init__(self, ros: RosTestNode, goal: Sequence[float] = GOAL,
                 goal_after: int = 10) -> None:

        self.ros = ros
        node = ros.node
        self.plant = PlantParams.from_config()
        self.truck = Truck(self.plant, (0.0, 0.0, 0.0), seed=7)
        self.radius = float(node_params('configuration_controller')['truck.wheel_radius'])
        self.goal, self.goal_after = goal, goal_after
        self.pose_pub = node.create_publisher(PoseStamped, 'pose', qos_profile_system_default)
        self.true_pub = node.create_publisher(PoseStamped, 'sim/true_pose',
                                              qos_profile_sensor_data)
        self.goal_pub = node.create_publisher(PoseStamped, 'goal_pose', QoSProfile(depth=10))
        self.feedback_pub = node.create_publisher(JointState, 'drive_feedback',
                                                  QoSProfile(depth=10))
        node.create_subscription(JointState, 'drive_command', self._on_command,
                                 QoSProfile(depth=100))
        node.create_subscription(DiagnosticStatus, 'controller_status', self._on_status, 100)
        self.published: list[int] = []                      # pose stamps [ns]
        self.commands: dict[int, tuple[float, float]] = {}   # stamp: (omega, delta)
        self.command = (0.0, 0.0)
        self.goal_sent_after: int | None = None
        self.reached_at: int | None = None                  # poses published by then
        self._timer = None

    def start(self) -> None:
        self._timer = self.ros.node.create_timer(0.1, self._step)

    def stop(self) -> None:
        self.ros.node.destroy_timer(self._timer)

    def _message(self, x: float, y: float, theta: float) -> PoseStamped:
        msg = PoseStamped()
        msg.header.stamp = self.ros.node.get_clock().now().to_msg()
        msg.header.frame_id = 'map'
        msg.pose.position.x, msg.pose.position.y = float(x), float(y)
        q = yaw_to_quaternion(float(theta))
        (msg.pose.orientation.x, msg.pose.orientation.y, msg.pose.orientation.z,
         msg.pose.orientation.w) = q
        return msg

    def _step(self) -> None:
        if self.published:
            for _ in range(round(0.1 * self.plant.inner_rate)):
                self.truck.step(*self.command)
        self.feedback_pub.publish(drive_feedback_message(
            DriveJoints.from_params(CONTROLLER.defaults()), self.truck.actuators.drive_state(),
            self.ros.node.get_clock().now().to_msg()))
        msg = self._message(*self.truck.measure())
        self.pose_pub.publish(msg)
        self.true_pub.publish(self._message(*self.truck.pose))
        self.published.append(stamp_ns(msg.header.stamp))

    def _on_command(self, msg: JointState) -> None:
        omega, delta = msg.velocity[1], msg.position[0]
        stamp = stamp_ns(msg.header.stamp)
        self.commands[stamp] = (omega, delta)
        self.command = (omega * self.radius, delta)
        if (self.goal_sent_after is None and len(self.published) >= self.goal_after
                and stamp == self.published[-1]):
            goal = self._message(*self.goal)
            self.goal_pub.publish(goal)
            self.goal_sent_after = len(self.published)

    def _on_status(self, msg: DiagnosticStatus) -> None:
        mode = {kv.key: kv.value for kv in msg.values}.get('mode')
        if self.goal_sent_after is not None and mode == 'reached' and self.reached_at is None:
            self.reached_at = len(self.published)


@dataclass
class RecordedRun:
    """A bag of the live loop and what the simulated truck saw of it."""

    bag: Path
    storage: str
    published: list[int]                       # pose stamps the truck published
    commands: dict[int, tuple[float, float]]   # commands the truck received
    goal_after: int                            # poses published before the goal
    recorder_output: str = ''
    extra: dict[str, Any] = field(default_factory=dict)


_RUNS: dict[str, RecordedRun] = {}


def recorded_run(tmp_path_factory: pytest.TempPathFactory, storage: str = 'mcap') -> RecordedRun:
    """The live loop under /truck1 recorded by `bag_record`; once per pytest process."""
    if storage not in _RUNS:
        _RUNS[storage] = _record_loop(tmp_path_factory.mktemp(f'run_{storage}'), storage)
    return _RUNS[storage]


def _record_loop(directory: Path, storage: str) -> RecordedRun:
    bag = directory / 'drive'
    processes = Processes(directory)
    ros = RosTestNode('sim_truck', NAMESPACE)
    try:
        recorder = processes.start('bag_record', '-o', str(bag), '--storage', storage,
                                   *ros_args(NAMESPACE))
        controller = processes.start('configuration_controller', *ros_args(NAMESPACE))
        sim = SimTruck(ros)
        node = ros.node
        # Everyone matched before the first pose: the controller and the recorder on pose
        # and goal_pose, the recorder on every topic that has a publisher, and this node on
        # the controller's drive_command (else the first commands can pass it by).
        ros.spin_until(lambda: (
            node.count_publishers(f'{NAMESPACE}/drive_command') >= 1
            and sim.pose_pub.get_subscription_count() >= 2
            and sim.feedback_pub.get_subscription_count() >= 2
            and sim.goal_pub.get_subscription_count() >= 2
            and sim.true_pub.get_subscription_count() >= 1
            and node.count_subscribers(f'{NAMESPACE}/drive_command') >= 2
            and node.count_subscribers(f'{NAMESPACE}/controller_status') >= 2
            and node.count_subscribers('/diagnostics') >= 1),
            'the controller and the recorder to come up', 40.0)
        sim.start()
        ros.spin_until(lambda: sim.reached_at is not None, 'the goal to be reached', 60.0)
        ros.spin_until(lambda: len(sim.published) >= sim.reached_at + 5, 'a few poses', 5.0)
        sim.stop()
        sim.pose_pub.wait_for_all_acked(Duration(seconds=5.0))
        ros.spin_until(lambda: sim.published[-1] in sim.commands, 'the last command', 5.0)
        assert recorder.stop() == 0, recorder.output()
        controller.stop()
        return RecordedRun(bag, storage, list(sim.published), dict(sim.commands),
                           sim.goal_sent_after, recorder.output())
    finally:
        processes.stop_all()
        ros.close()


# --- bags written with rosbags, the way rosbag2 writes them ------------------------------

def graph_qos(reliability: QosReliability) -> Qos:
    """A publisher's QoS as a Jazzy recorder gets it from the graph (and writes it)."""
    return Qos(QosHistory.UNKNOWN, 0, reliability, QosDurability.VOLATILE, INFINITE, INFINITE,
               QosLiveliness.AUTOMATIC, INFINITE, False)


def _time(ns: int) -> Any:
    return T['builtin_interfaces/msg/Time'](sec=ns // 10**9, nanosec=ns % 10**9)


def _header(ns: int, frame: str) -> Any:
    return T['std_msgs/msg/Header'](stamp=_time(ns), frame_id=frame)


def pose_message(ns: int, x: float, y: float, theta: float, frame: str = 'map') -> Any:
    """A rosbags geometry_msgs/PoseStamped."""
    qx, qy, qz, qw = yaw_to_quaternion(theta)
    return T['geometry_msgs/msg/PoseStamped'](
        header=_header(ns, frame),
        pose=T['geometry_msgs/msg/Pose'](
            position=T['geometry_msgs/msg/Point'](x=x, y=y, z=0.0),
            orientation=T['geometry_msgs/msg/Quaternion'](x=qx, y=qy, z=qz, w=qw)))


def command_message(ns: int, omega: float, delta: float) -> Any:
    """A rosbags sensor_msgs/JointState as the controller sends it."""
    import numpy as np
    return T['sensor_msgs/msg/JointState'](
        header=_header(ns, 'base_link'), name=['steering_joint', 'traction_joint'],
        position=np.array([delta, math.nan]), velocity=np.array([math.nan, omega]),
        effort=np.array([], dtype=float))


def feedback_message(ns: int, state: DriveState) -> Any:
    """A rosbags sensor_msgs/JointState as the PLC bridge sends it."""
    import numpy as np
    names, position, velocity = DriveJoints.from_params(CONTROLLER.defaults()).feedback(state)
    return T['sensor_msgs/msg/JointState'](
        header=_header(ns, 'base_link'), name=list(names), position=np.array(position),
        velocity=np.array(velocity), effort=np.array([], dtype=float))


def status_message(mode: str) -> Any:
    """A rosbags diagnostic_msgs/DiagnosticStatus with the controller's mode."""
    kv = T['diagnostic_msgs/msg/KeyValue']
    return T['diagnostic_msgs/msg/DiagnosticStatus'](
        level=0, name='configuration_controller: configuration controller', message=mode,
        hardware_id='', values=[kv(key='mode', value=mode)])


class _ReportingBrain(SupervisorBrain):
    """The supervisor's mode as the node publishes it right after each fix (`reported`)."""

    reported = ''

    def on_fix(self, *args: Any) -> tuple[float, float]:
        command = super().on_fix(*args)
        self.reported = self.supervisor.report().mode
        return command


@dataclass
class Drive:
    """What a synthetic drive bag holds."""

    bag: Path
    start_ns: int                                  # the first message's timestamp
    poses: list[tuple[int, int]]                   # (receive time, stamp) [ns]
    commands: dict[int, tuple[float, float]]       # stamp: (omega, delta), pose answers
    goal_ns: int
    reached_ns: int | None
    messages: list[tuple[str, int, bytes]]         # (topic, timestamp, data) in bag order


def write_drive_bag(path: Path, storage: str = 'mcap', namespace: str = '',
                    seconds: float = 16.0, goal: Sequence[float] = GOAL,
                    rosbag2_style: bool = False, pose_type: str = 'geometry_msgs/msg/PoseStamped',
                    goal_at: float = 1.05) -> Drive:
    """A drive of the simulated truck under a `Supervisor` with the shipped parameters.

    The PLC's feedback comes every 40 ms of the inner loop (and once before the first pose),
    stamped and received when it is measured; the supervisor sees every message in bag order.
    """
    params = node_params('configuration_controller')
    brain = _ReportingBrain(Supervisor.from_params(params))
    radius = float(params['truck.wheel_radius'])
    t0 = 1_797_000_000 * 10**9 + 123_456_789
    loop = ClosedLoop(Truck(PlantParams.from_config(), (0.0, 0.0, 0.0), seed=11), [brain], 0.1,
                      t0_ns=t0, arrival_delay=1e-3, record_feedback=True)
    events: list[tuple[str, int, Any]] = []
    poses, commands = [], {}
    goal_ns = t0 + round(goal_at * 1e9)
    goal_sent, reached_ns, command = False, None, (0.0, 0.0)

    def feedback(fed: list[tuple[int, int, DriveState]]) -> None:
        events.extend(('drive_feedback', ns, feedback_message(ns, state)) for ns, _, state in fed)

    feedback(loop.feed(-0.04))
    for _ in range(round(seconds / loop.period)):
        if not goal_sent and loop.t0_ns + round(loop.t * 1e9) > goal_ns:
            events.append(('goal_pose', goal_ns, pose_message(goal_ns - 500_000, *goal)))
            loop.set_goal(0, goal)
            goal_sent = True
        sample = loop.sample()
        stamp = sample.stamp_ns
        received = stamp + 1_000_000            # the recorder's clock: 1 ms later
        events.append(('pose', received, pose_message(stamp, *(a[0] for a in sample.fixes))))
        poses.append((received, stamp))
        command = (float(sample.command[0][0]), float(sample.command[1][0]))
        omega = command[0] / radius
        commands[stamp] = (omega, command[1])
        events.append(('drive_command', received + 1_000_000,
                       command_message(stamp, omega, command[1])))
        events.append(('controller_status', received + 1_100_000,
                       status_message(brain.reported)))
        if goal_sent and reached_ns is None and brain.reported == 'reached':
            reached_ns = received
        feedback(sample.feedback)
    # A stop from the controller's timer: stamped with its own time, it answers no pose.
    end = t0 + round(seconds * 1e9)
    events.append(('drive_command', end + 2_000_000, command_message(end, 0.0, command[1])))
    prefix = namespace.rstrip('/')
    types = {'pose': pose_type, 'goal_pose': 'geometry_msgs/msg/PoseStamped',
             'drive_command': 'sensor_msgs/msg/JointState',
             'drive_feedback': 'sensor_msgs/msg/JointState',
             'controller_status': 'diagnostic_msgs/msg/DiagnosticStatus'}
    offers = {'pose': QosReliability.BEST_EFFORT, 'goal_pose': QosReliability.RELIABLE,
              'drive_command': QosReliability.RELIABLE,
              'drive_feedback': QosReliability.RELIABLE,
              'controller_status': QosReliability.RELIABLE}
    messages = []
    plugin = StoragePlugin.MCAP if storage == 'mcap' else StoragePlugin.SQLITE3
    with Writer(path, version=9, storage_plugin=plugin) as writer:
        connections = {
            name: writer.add_connection(f'{prefix}/{name}', msgtype, typestore=TYPESTORE,
                                        offered_qos_profiles=[graph_qos(offers[name])])
            for name, msgtype in types.items()}
        for name, timestamp, msg in sorted(events, key=lambda e: e[1]):
            if name == 'pose' and pose_type != 'geometry_msgs/msg/PoseStamped':
                msg = command_message(stamp_ns(msg.header.stamp), 0.0, 0.0)
            data = bytes(TYPESTORE.serialize_cdr(msg, connections[name].msgtype))
            writer.write(connections[name], timestamp, data)
            messages.append((f'{prefix}/{name}', timestamp, data))
    if rosbag2_style:
        _as_rosbag2_writes_it(path)
    return Drive(path, messages[0][1], poses, commands, goal_ns, reached_ns, messages)


def _as_rosbag2_writes_it(path: Path) -> None:
    """Rename and annotate the bag the way `ros2 bag record` (Jazzy) leaves it.

    Storage file `<name>_0.<ext>`, `ros_distro: jazzy`, `custom_data: ~`, rosbag2's key order.
    """
    meta_path = path / 'metadata.yaml'
    info = yaml.safe_load(meta_path.read_text())['rosbag2_bagfile_information']
    old = path / info['relative_file_paths'][0]
    new = old.with_name(f'{path.name}_0{old.suffix}')
    old.rename(new)
    info['relative_file_paths'] = [new.name]
    info['files'][0]['path'] = new.name
    info['custom_data'] = None
    info['ros_distro'] = 'jazzy'
    order = ('version', 'storage_identifier', 'duration', 'starting_time', 'message_count',
             'topics_with_message_count', 'compression_format', 'compression_mode',
             'relative_file_paths', 'files', 'custom_data', 'ros_distro')
    ordered = {key: info[key] for key in order}
    meta_path.write_text(yaml.safe_dump({'rosbag2_bagfile_information': ordered},
                                        sort_keys=False).replace(': null', ': ~'))


def read_bag(path: Path) -> dict[str, list[tuple[int, bytes]]]:
    """Every message of a bag by topic: (timestamp, data)."""
    from rosbags.rosbag2 import Reader
    topics: dict[str, list[tuple[int, bytes]]] = {}
    with Reader(path) as reader:
        for conn, timestamp, data in reader.messages():
            topics.setdefault(conn.topic, []).append((timestamp, data))
    return topics


def yaw_of(msg: Any) -> float:
    """Heading of a PoseStamped."""
    q = msg.pose.orientation
    return quaternion_to_yaw(q.x, q.y, q.z, q.w)
