"""What `bringup` and its drills hear of a truck's graph: one `Observer` of its topics.

`Observer` subscribes each topic once, keeps the latest of each and times what it hears on
its node's ROS clock in s after `start()` (the goal), so that bringup's progress and timeout
and a drill's figures count on one clock. From the goal on it keeps a `RunTrace` for the plot
in bounded memory. A drill needs two topics more, `sim/true_odom` and `/diagnostics`, and
every message kept with its time: `Observer.listen` subscribes them and hands each message,
timed, to a `Listener` (`forklift_nav.tools.drill_run.DrillRecorder`).
"""
from __future__ import annotations

import contextlib
from dataclasses import fields
import math
from typing import Protocol

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data, QoSProfile
from sensor_msgs.msg import JointState

from forklift_nav.core.drive_joints import DriveJoints, JointStateRefused
from forklift_nav.ros.messages import planar_pose, read_drive_command, read_drive_feedback
from forklift_nav.sim.scenario import Trace

TRACE_CAPACITY = 4000         # samples kept for the plot: 6.7 min at 10 Hz, then decimated


class RunTrace:
    """A run's samples for the plot, never more than `capacity` of them.

    When full, every other sample is dropped and from then on only every `stride`-th is
    taken, so that a run of any length keeps evenly spaced samples over its whole time in
    bounded memory.
    """

    def __init__(self, capacity: int = TRACE_CAPACITY) -> None:
        if capacity < 2 or capacity % 2:
            raise ValueError(f'capacity must be an even number >= 2, not {capacity}')
        self.capacity = capacity
        self.trace = Trace()
        self.stride = 1
        self.offered = 0

    def add(self, t: float, true_pose: tuple[float, float, float],
            measured: tuple[float, float, float], command: tuple[float, float],
            feedback: tuple[float, float], mode: str) -> None:
        """Offer one sample; it is kept if it falls on the stride."""
        k, self.offered = self.offered, self.offered + 1
        if k % self.stride:
            return
        tr = self.trace
        if len(tr.t) >= self.capacity:
            for f in fields(Trace):
                del getattr(tr, f.name)[1::2]
            self.stride *= 2
            if k % self.stride:
                return
        tr.t.append(t)
        tr.true_pose.append(true_pose)
        tr.measured.append(measured)
        tr.v_d.append(command[0])
        tr.delta_d.append(command[1])
        tr.v.append(feedback[0])
        tr.delta.append(feedback[1])
        tr.mode.append(mode)


class Listener(Protocol):
    """Takes the messages an `Observer` hears, each with its time [s after the goal]."""

    def on_pose(self, t: float, msg: PoseStamped) -> None:
        """A `pose`."""

    def on_status(self, t: float, msg: DiagnosticStatus, values: dict[str, str]) -> None:
        """A `controller_status` and its key values."""

    def on_odom(self, t: float, msg: Odometry) -> None:
        """A `sim/true_odom`."""

    def on_diagnostics(self, t: float, msg: DiagnosticArray) -> None:
        """A `/diagnostics` array."""

    def shift(self, dt: float) -> None:
        """The goal went out: times count from `dt` s later, those kept must move by -dt."""


class Observer:
    """Watches the graph's topics: poses, commands, feedback, the truth and the status.

    Each topic is subscribed once, here or by `listen`; with `simulated=False` (a real truck:
    no truth to hear, nor a grant for it) nothing under sim/. Times are on the node's ROS
    clock, in s after `start()`; from then on it keeps a `RunTrace`.
    """

    def __init__(self, node: Node, ns: str, joints: DriveJoints, simulated: bool = True) -> None:
        self.prefix = f'{ns.rstrip("/")}/' if ns else ''
        self.node = node
        self.joints = joints
        self.simulated = simulated
        self.runs = RunTrace()
        self.recording = False
        self.heard: set[str] = set()       # the topics a message came on
        self.status: DiagnosticStatus | None = None
        self.status_t = -math.inf          # when the last controller_status arrived
        self.modes_seen: set[str] = set()
        self.pose: PoseStamped | None = None
        self.true_pose: tuple[float, float, float] | None = None
        self.feedback = (0.0, 0.0)
        self.command = (0.0, 0.0)
        self.listener: Listener | None = None
        self._values: dict[str, str] = {}
        self.t0_ns = self._clock_ns()
        prefix = self.prefix
        node.create_subscription(PoseStamped, f'{prefix}pose', self._on_pose,
                                 qos_profile_sensor_data)
        if simulated:
            node.create_subscription(PoseStamped, f'{prefix}sim/true_pose', self._on_true,
                                     qos_profile_sensor_data)
        node.create_subscription(JointState, f'{prefix}drive_command', self._on_command, 10)
        node.create_subscription(JointState, f'{prefix}drive_feedback', self._on_feedback,
                                 qos_profile_sensor_data)
        node.create_subscription(DiagnosticStatus, f'{prefix}controller_status',
                                 self._on_status, 10)
        self.goal_pub = node.create_publisher(PoseStamped, f'{prefix}goal_pose',
                                              QoSProfile(depth=10))

    def listen(self, listener: Listener) -> None:
        """From now on hand every message to `listener`, sim/true_odom and /diagnostics too.

        Those two are subscribed with the first listener: only a drill needs them, and an
        SROS2 enclave of bringup's need not grant them.
        """
        if self.listener is None:
            if self.simulated:
                self.node.create_subscription(Odometry, f'{self.prefix}sim/true_odom',
                                              self._on_odom, QoSProfile(depth=100))
            self.node.create_subscription(DiagnosticArray, '/diagnostics',
                                          self._on_diagnostics, 50)
        self.listener = listener

    @property
    def trace(self) -> Trace:
        """The samples since `start()`."""
        return self.runs.trace

    def start(self) -> None:
        """The goal goes out now: times count from here (earlier ones shift), the trace starts."""
        now_ns = self._clock_ns()
        shift, self.t0_ns = (now_ns - self.t0_ns) * 1e-9, now_ns
        self.status_t -= shift
        if self.listener is not None:
            self.listener.shift(shift)
        self.runs = RunTrace(self.runs.capacity)
        self.recording = True

    def now(self) -> float:
        """[s] since `start()` (since the observer was made, before it), on the ROS clock."""
        return (self._clock_ns() - self.t0_ns) * 1e-9

    def _clock_ns(self) -> int:
        return self.node.get_clock().now().nanoseconds

    def values(self) -> dict[str, str]:
        """The key values of the last controller_status."""
        return dict(self._values)

    @property
    def mode(self) -> str:
        """The controller's mode in its last status ('' before any)."""
        return self._values.get('mode', '')

    @property
    def goals_accepted(self) -> int:
        """How many goals the controller says it has taken (since it started)."""
        return int(self._values.get('goals_accepted', 0) or 0)

    def _on_pose(self, msg: PoseStamped) -> None:
        t = self.now()
        self.pose = msg
        self.heard.add('pose')
        if self.recording:
            measured = planar_pose(msg)
            self.runs.add(t, self.true_pose or measured, measured, self.command,
                          self.feedback, self.mode)
        if self.listener is not None:
            self.listener.on_pose(t, msg)

    def _on_true(self, msg: PoseStamped) -> None:
        self.true_pose = planar_pose(msg)
        self.heard.add('sim/true_pose')

    def _on_command(self, msg: JointState) -> None:
        with contextlib.suppress(JointStateRefused):      # the bridge reports refusals
            self.command = read_drive_command(self.joints, msg)

    def _on_feedback(self, msg: JointState) -> None:
        self.heard.add('drive_feedback')
        with contextlib.suppress(JointStateRefused):
            state = read_drive_feedback(self.joints, msg)
            self.feedback = (state.v, state.delta)

    def _on_status(self, msg: DiagnosticStatus) -> None:
        self.status, self.status_t = msg, self.now()
        self._values = {kv.key: kv.value for kv in msg.values}
        self.modes_seen.add(self.mode)
        if self.listener is not None:
            self.listener.on_status(self.status_t, msg, self.values())

    def _on_odom(self, msg: Odometry) -> None:
        if self.listener is not None:
            self.listener.on_odom(self.now(), msg)

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        if self.listener is not None:
            self.listener.on_diagnostics(self.now(), msg)
