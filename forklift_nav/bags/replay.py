"""Offline replay: a bag's poses and goals through the controller library, at CPU speed.

Feeds the bag's `pose`, `drive_feedback` and `goal_pose` through `Supervisor` exactly as the
`configuration_controller` node does (bag time as the arrival time, `on_tick` every
`CHECK_PERIOD` and after every feedback sample), so with the recorded parameters it computes
what the node computed. It compares the commands with the recorded `drive_command`, matched
by stamp (a command carries the stamp of the pose it answers; the node's fault stops between
poses answer none and are only counted), and reports the poses, the matched commands, the
largest and RMS differences of v_d and delta_d, and when each goal arrived and was reached
(computed, and as the recorded `controller_status` said). Other parameters than the shipped
ones show what another gain set would have commanded on the same drive. The command line is
`forklift_nav.tools.replay_cli`.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
import math
from pathlib import Path
from typing import Any

from rosbags.rosbag2 import Reader
from rosbags.typesys.stores.ros2_jazzy import (
    diagnostic_msgs__msg__DiagnosticStatus as DiagnosticStatus,
)
import yaml

from forklift_nav.bags.cdr import decode_joint_state, decode_pose, JOINT_STATE, POSE
from forklift_nav.bags.reader import BagError, deserialize, find_topic, open_bag, read_messages
from forklift_nav.core.control_laws import DriveCommand
from forklift_nav.core.drive_joints import DriveJoints, JointStateRefused
from forklift_nav.core.geometry import quaternion_to_yaw
from forklift_nav.core.parameters import CONTROLLER
from forklift_nav.core.supervisor import CHECK_PERIOD, Supervisor

STATUS = 'diagnostic_msgs/msg/DiagnosticStatus'
NAN = math.nan


def load_params(params_file: Path | None = None,
                overrides: Sequence[str] = ()) -> tuple[dict[str, Any], dict[str, Any]]:
    """(all parameters, the ones changed from the shipped file) for a replay.

    `params_file` is a ROS 2 params file (its sections for the `configuration_controller`);
    `overrides` are `name=value` (or `name:=value`) as after `-p`. Every value goes through
    the node's schema (`core.parameters.CONTROLLER`), as the node would take it.
    """
    defaults = CONTROLLER.resolve()
    # A file that cannot be read is a ParamsFileError (a ValueError) naming it.
    params = CONTROLLER.resolve(params_file) if params_file is not None else dict(defaults)
    for item in overrides:
        name, sep, text = item.partition(':=') if ':=' in item else item.partition('=')
        if not sep or not name:
            raise ValueError(f'-p wants NAME=VALUE, not {item!r}')
        try:
            value = yaml.safe_load(text)
        except yaml.YAMLError:
            raise ValueError(f'-p {name}: {text!r} is not a value') from None
        params.update(CONTROLLER.check({name: value}))
    Supervisor.from_params(params)        # refuse what the node would refuse
    changed = {k: v for k, v in params.items() if v != defaults[k]}
    return params, changed


@dataclass
class Goal:
    """A goal message and what became of it [s since the bag's start]."""

    t: float
    x: float
    y: float
    theta: float
    accepted: bool
    why: str
    cancel: bool = False                      # an empty frame_id: stop, forget the goal
    reached_at: float | None = None           # computed
    recorded_reached_at: float | None = None  # from the recorded controller_status


@dataclass
class Comparison:
    """Computed against recorded commands, over the poses both answered."""

    matched: int
    v_max: float | None          # [m/s] largest |computed - recorded| v_d
    v_rms: float | None
    delta_max: float | None      # [rad]
    delta_rms: float | None


@dataclass
class ReplayResult:
    """Per pose: the computed command and state; per stamp: the recorded command."""

    bag: str
    namespace: str
    changed_params: dict[str, Any]
    wheel_radius: float           # [m] of the replay: drive_command carries v_d / r_r
    t: list[float] = field(default_factory=list)            # [s] since the bag's start
    stamps: list[int] = field(default_factory=list)         # pose header.stamp [ns]
    poses: list[tuple[float, float, float]] = field(default_factory=list)
    commands: list[tuple[float, float]] = field(default_factory=list)   # NaN: refused pose
    nav: list[tuple[float, float, float]] = field(default_factory=list)  # rho, alpha, phi
    modes: list[str] = field(default_factory=list)
    # stamp: traction joint velocity [rad/s], steering angle [rad] of drive_command
    recorded: dict[int, tuple[float, float]] = field(default_factory=dict)
    recorded_t: dict[int, float] = field(default_factory=dict)  # stamp: bag time [s]
    goals: list[Goal] = field(default_factory=list)
    poses_refused: int = 0
    tick_stops: int = 0          # fault-stop commands between poses (timer, feedback samples)

    def compare(self) -> Comparison:
        """Max and RMS differences over the commands matched by stamp."""
        dv, dd = [], []
        r = self.wheel_radius
        for stamp, (v, delta) in zip(self.stamps, self.commands, strict=True):
            recorded = self.recorded.get(stamp)
            if recorded is not None and stamp and not math.isnan(v):
                # In the units sent (v_d / r_r), so that equal commands differ by exactly 0.
                dv.append((v / r - recorded[0]) * r)
                dd.append(delta - recorded[1])
        if not dv:
            return Comparison(0, None, None, None, None)
        return Comparison(len(dv), max(map(abs, dv)), math.sqrt(sum(d * d for d in dv) / len(dv)),
                          max(map(abs, dd)), math.sqrt(sum(d * d for d in dd) / len(dd)))

    def to_json(self) -> dict[str, Any]:
        """The report as plain JSON types (no per-pose series)."""
        answered = {s for s, (v, _) in zip(self.stamps, self.commands, strict=True)
                    if s and not math.isnan(v)}
        return {'bag': self.bag, 'namespace': self.namespace,
                'changed_params': self.changed_params, 'poses': len(self.poses),
                'poses_refused': self.poses_refused, 'commands_computed': len(answered),
                'commands_recorded': len(self.recorded),
                'recorded_without_pose': len(self.recorded.keys() - answered),
                'tick_stops': self.tick_stops, **asdict(self.compare()),
                'goals': [asdict(g) for g in self.goals]}


class _Replayer:
    """Feeds one bag's messages to a Supervisor the way the node's callbacks do."""

    def __init__(self, params: Mapping[str, Any], result: ReplayResult, start_ns: int) -> None:
        self.sup = Supervisor.from_params(params)
        self.tick = CHECK_PERIOD                # the node's timer
        self.joints = DriveJoints.from_params(params)
        self.result = result
        self.start = start_ns * 1e-9
        self.next_tick: float | None = None
        self.goal: Goal | None = None
        self.recorded_mode = ''

    def advance_to(self, now: float) -> None:
        """The node's timer: on_tick every tick up to `now`."""
        if self.next_tick is None:
            self.next_tick = now + self.tick
        while self.next_tick <= now:
            if self.sup.on_tick(self.next_tick) is not None:
                self.result.tick_stops += 1
            self.next_tick += self.tick

    def on_pose(self, data: bytes, now: float) -> None:
        stamp, frame_id, (x, y, _z, *orientation) = decode_pose(data)
        command = self.sup.on_pose(frame_id, x, y, orientation, now, stamp or None)
        r = self.result
        if command is None:
            r.poses_refused += 1
            command = DriveCommand(NAN, NAN)
        report = self.sup.report()
        t = now - self.start
        r.t.append(t)
        r.stamps.append(stamp)
        r.poses.append((x, y, quaternion_to_yaw(*orientation)))
        r.commands.append((command[0], command[1]))
        r.nav.append((report.rho, report.alpha, report.phi))
        r.modes.append(report.mode)
        if self.goal is not None and self.goal.reached_at is None and report.mode == 'reached':
            self.goal.reached_at = t

    def on_goal(self, data: bytes, now: float) -> None:
        _stamp, frame_id, (x, y, z, *orientation) = decode_pose(data)
        accepted, why = self.sup.on_goal(frame_id, (x, y, z), orientation)
        goal = Goal(now - self.start, x, y, quaternion_to_yaw(*orientation), accepted, why,
                    cancel=not frame_id)
        self.result.goals.append(goal)
        if goal.cancel:
            self.goal = None
        elif accepted:              # a refused goal leaves the truck as it was
            self.goal = goal
            self.recorded_mode = ''

    def on_feedback(self, data: bytes, now: float) -> None:
        stamp, names, position, velocity = decode_joint_state(data)
        try:
            state = self.joints.read_feedback(names, position, velocity)
        except JointStateRefused:
            return                         # the node refuses it too
        self.sup.on_feedback(state, stamp or round(now * 1e9), now)
        if self.sup.on_tick(now) is not None:     # the node checks its timeouts here too
            self.result.tick_stops += 1

    def on_command(self, data: bytes, now: float) -> None:
        stamp, names, position, velocity = decode_joint_state(data)
        try:
            steer, traction = self.joints.locate(names, position, velocity)
        except JointStateRefused:
            return                         # not a command of this controller's joints
        # In the units sent (v_d / r_r), so that equal commands differ by exactly 0.
        omega, delta = float(velocity[traction]), float(position[steer])
        self.result.recorded.setdefault(stamp, (omega, delta))
        self.result.recorded_t.setdefault(stamp, now - self.start)

    def on_status(self, data: bytes, now: float) -> None:
        values = {kv.key: kv.value for kv in deserialize(data, STATUS, DiagnosticStatus).values}
        mode = values.get('mode', '')
        if (self.goal is not None and self.goal.recorded_reached_at is None
                and mode == 'reached' and self.recorded_mode != 'reached'):
            self.goal.recorded_reached_at = now - self.start
        self.recorded_mode = mode


def _namespace(reader: Reader, namespace: str | None) -> str:
    if namespace is not None:
        return '/' + namespace.strip('/') if namespace.strip('/') else ''
    candidates = sorted(c.topic[:-len('/pose')] for c in reader.connections
                        if c.topic.endswith('/pose') and c.msgtype == POSE)
    if len(candidates) == 1:
        return candidates[0]
    if not candidates:
        raise BagError(f'{reader.path} has no geometry_msgs/PoseStamped pose topic (topics: '
                       f"{', '.join(sorted(c.topic for c in reader.connections)) or 'none'})")
    raise BagError(f"{reader.path} has pose topics in several namespaces "
                   f"({', '.join(c or '/' for c in candidates)}); choose one with --namespace")


def replay(bag: Path | str, params: Mapping[str, Any] | None = None,
           namespace: str | None = None,
           changed_params: Mapping[str, Any] | None = None) -> ReplayResult:
    """Run the bag's poses and goals through a Supervisor built from `params`."""
    params = dict(params if params is not None else CONTROLLER.resolve())
    reader = open_bag(bag)
    try:
        ns = _namespace(reader, namespace)
        pose = find_topic(reader, f'{ns}/pose', POSE)
        if pose is None:
            raise BagError(f'{reader.path} has no topic {ns}/pose')
        topics = {'pose': pose, 'goal': find_topic(reader, f'{ns}/goal_pose', POSE),
                  'command': find_topic(reader, f'{ns}/drive_command', JOINT_STATE),
                  'feedback': find_topic(reader, f'{ns}/drive_feedback', JOINT_STATE),
                  'status': find_topic(reader, f'{ns}/controller_status', STATUS)}
        result = ReplayResult(str(bag), ns or '/', dict(changed_params or {}),
                              float(params['truck.wheel_radius']))
        replayer = _Replayer(params, result, reader.start_time)
        handlers = {pose.id: replayer.on_pose}
        for key, handler in (('goal', replayer.on_goal), ('command', replayer.on_command),
                             ('feedback', replayer.on_feedback),
                             ('status', replayer.on_status)):
            topic = topics[key]
            if topic is not None:
                handlers[topic.id] = handler
        connections = [c for c in topics.values() if c is not None]
        for conn, stamp, data in read_messages(reader, connections):
            now = stamp * 1e-9
            replayer.advance_to(now)
            try:
                handlers[conn.id](data, now)
            except Exception as exc:   # a message that is not what its topic says
                raise BagError(f'{reader.path}: bad {conn.msgtype} message on {conn.topic}: '
                               f'{exc}') from None
    finally:
        reader.close()
    return result


def summary(result: ReplayResult) -> str:
    """The report as readable lines."""
    data = result.to_json()
    changed = ', '.join(f'{k}={v}' for k, v in result.changed_params.items()) or 'as shipped'
    lines = [f'replay of {result.bag} (namespace {result.namespace}), parameters {changed}',
             f"  poses              {data['poses']} ({data['poses_refused']} refused, "
             f"{data['tick_stops']} fault stops between poses), goals {len(result.goals)} "
             f'({sum(g.accepted for g in result.goals)} accepted)',
             f"  commands           {data['commands_computed']} computed, "
             f"{data['commands_recorded']} recorded, {data['matched']} matched by stamp "
             f"({data['recorded_without_pose']} recorded answer no pose of the bag: "
             'timer stops, last words)']
    if data['matched']:
        lines += [f"  v_d difference     max {data['v_max']:.3g} m/s, RMS {data['v_rms']:.3g} m/s",
                  f"  delta_d difference max {data['delta_max']:.3g} rad, "
                  f"RMS {data['delta_rms']:.3g} rad"]
    else:
        lines.append('  no recorded drive_command to compare with')
    for k, g in enumerate(result.goals, start=1):
        if g.cancel:
            lines.append(f'  goal {k}             cancelled at {g.t:.2f} s')
            continue
        if not g.accepted:
            lines.append(f'  goal {k}             at {g.t:.2f} s refused: {g.why}')
            continue
        reached = ('not reached' if g.reached_at is None
                   else f'reached at {g.reached_at:.2f} s ({g.reached_at - g.t:.2f} s after)')
        recorded = ('' if g.recorded_reached_at is None
                    else f'; recorded status: reached at {g.recorded_reached_at:.2f} s')
        lines.append(f'  goal {k}             ({g.x:.3f}, {g.y:.3f}, {g.theta:.3f}) at '
                     f'{g.t:.2f} s: {reached}{recorded}')
    return '\n'.join(lines)


