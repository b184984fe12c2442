"""`bringup`: the whole node graph in one command (what the launch file does where there is one).

    bringup [--params-file F] [--namespace NS] [--real] [--start X Y THETA]
            [--goal X Y THETA [--timeout S] [--plot FILE.png]] [--record DIR]
            [--drill FILE.yaml [--drill-report FILE.json]]

By default it starts `plant_simulator` (hardware mode: NAV200 and PLC emulators on ptys),
`nav200_driver` and `plc_bridge` on those ptys, and `configuration_controller`; with `--real`
it leaves the simulator out and the driver and bridge open the ports of the params file. With
`--record DIR` it also runs `bag_record` into a new bag `DIR/rosbag2_<date>-<time>`. With
`--goal` it sends the goal once poses flow, waits for the controller to report it reached,
prints the final error (from `sim/true_pose` when simulated), optionally draws the run, and
stops; without it runs until Ctrl-C. Stopping is clean and in an order that leaves the truck
commanded to zero: the controller first (it sends a zero-speed command), then the bridge (a
last zero frame with enable off), then the recorder and the rest.

With `--drill FILE.yaml` (simulated, with `--goal`) it injects the file's faults on time and
prints their measured figures (`forklift_nav.tools.drill`, `drill_run`, `drill_figures`); a bad
drill file is refused with one line and exit code 2 before any process starts.
"""
from __future__ import annotations

import argparse
from collections.abc import Sequence
import contextlib
from datetime import datetime
import math
import os
from pathlib import Path
import signal
import subprocess
import sys
import threading
import time

from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped
import rclpy
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data, QoSProfile
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState
import yaml

from forklift_nav.core.drive_joints import DriveJoints, JointStateRefused
from forklift_nav.core.geometry import wrap_angle
from forklift_nav.core.parameters import CONTROLLER
from forklift_nav.params.params_file import default_params_file
from forklift_nav.ros.messages import planar_pose, read_drive_command, read_drive_feedback
from forklift_nav.ros.node_main import init, stop_on_signals
from forklift_nav.sim.scenario import ScenarioResult, Trace
from forklift_nav.tools.cli import OneLineParser
from forklift_nav.tools.drill import Drill, DrillError, load_drill
from forklift_nav.tools.drill_run import run_drill
from forklift_nav.tools.send_goal import goal_message

# What a drill may kill or pause: the graph's nodes but the truck (plant_simulator) and the
# recorder (a restart would need a new bag).
DRILL_NODES = ('nav200_driver', 'plc_bridge', 'configuration_controller')
DRILL_TRUE_POSE_RATE = 50.0   # [Hz] sim/true_odom in a drill: 0.1 s acceleration windows


def executables_dir() -> Path:
    """Where the package's executables are.

    Beside this one (colcon's lib/forklift_nav, or the venv's bin), else beside the
    interpreter.
    """
    beside = Path(sys.argv[0]).resolve().parent
    return beside if (beside / 'plant_simulator').exists() else Path(sys.executable).parent


def build_parser() -> argparse.ArgumentParser:
    """The command line of `bringup`."""
    parser = OneLineParser(prog='bringup', description=__doc__.splitlines()[0])
    parser.add_argument('--params-file', type=Path, default=None)
    parser.add_argument('--namespace', default='', help='e.g. /truck1')
    parser.add_argument('--real', action='store_true', help='real NAV200 and PLC, no simulator')
    parser.add_argument('--start', nargs=3, type=float, default=(3.0, 3.0, 0.0),
                        metavar=('X', 'Y', 'THETA'), help='simulated start pose')
    parser.add_argument('--goal', nargs=3, type=float, metavar=('X', 'Y', 'THETA'))
    parser.add_argument('--timeout', type=float, default=90.0, help='[s] to reach the goal')
    parser.add_argument('--plot', type=Path, help='draw the run (with --goal)')
    parser.add_argument('--record', type=Path, metavar='DIR',
                        help='record the run as a new bag DIR/rosbag2_<date>-<time>')
    parser.add_argument('--log-dir', type=Path, default=Path('out/logs'))
    parser.add_argument('--drill', type=Path, metavar='FILE.yaml',
                        help='inject the faults of a drill file (simulated, with --goal)')
    parser.add_argument('--drill-report', type=Path, metavar='FILE.json',
                        help="write the drill's figures as JSON")
    return parser


def check_drill(parser: argparse.ArgumentParser, args: argparse.Namespace) -> Drill | None:
    """The drill of the command line, checked; a refusal exits with one line and code 2."""
    if args.drill is None:
        if args.drill_report is not None:
            parser.error('--drill-report needs --drill')
        return None
    if args.real:
        parser.error('--drill runs on the simulated graph, not with --real')
    if args.goal is None:
        parser.error('--drill needs --goal (its times count from the goal)')
    try:
        drill = load_drill(args.drill, DRILL_NODES)
    except DrillError as exc:
        parser.error(str(exc))
    if drill.last_onset >= args.timeout:
        parser.error(f'{args.drill}: a fault at {drill.last_onset:g} s comes after '
                     f'--timeout {args.timeout:g} s')
    return drill


def write_run_params(path: Path, namespace: str,
                     per_node: dict[str, dict[str, object]]) -> Path:
    """A params file that gives each node this run's values by its fully qualified name.

    Such an entry beats every wildcard entry of the shipped file (`/**`, `/**/<node>`), which a
    `-p name:=value` override would not (README, "Parameter files").
    """
    ns = namespace.rstrip('/')
    path.write_text(yaml.safe_dump({f'{ns}/{node}': {'ros__parameters': values}
                                    for node, values in per_node.items()}))
    return path


class Graph:
    """The node processes of one truck; `stop()` ends them in a safe order."""

    def __init__(self, args: argparse.Namespace) -> None:
        self.args = args
        ns = args.namespace.rstrip('/')
        links = Path('/tmp/forklift_nav') / (ns.strip('/') or 'default')
        nav200, plc = str(links / 'nav200'), str(links / 'plc')
        args.log_dir.mkdir(parents=True, exist_ok=True)
        self.links = (nav200, plc)
        x, y, theta = args.start
        simulated = {'plant_simulator': {'start': {'x': x, 'y': y, 'theta': theta},
                                         'nav200_link': nav200, 'plc_link': plc},
                     'nav200_driver': {'port': nav200}, 'plc_bridge': {'port': plc}}
        if getattr(args, 'drill', None) is not None:
            simulated['plant_simulator']['true_pose_rate'] = DRILL_TRUE_POSE_RATE
        run_file = write_run_params(args.log_dir / 'bringup_params.yaml', ns,
                                    {} if args.real else simulated)
        ros = ['--ros-args', '--params-file', str(args.params_file or default_params_file()),
               '--params-file', str(run_file)] + (['-r', f'__ns:={ns}'] if ns else [])
        self.procs: list[tuple[str, subprocess.Popen]] = []
        self.commands: dict[str, list[str]] = {}
        if not args.real:
            self._start('plant_simulator', ros)
            self._wait_for_paths([nav200, plc])
        for name in ('nav200_driver', 'plc_bridge', 'configuration_controller'):
            self._start(name, ros)
        if args.record is not None:
            # A new bag per run, named as rosbag2 names them, so earlier runs are kept.
            bag = args.record / datetime.now().strftime('rosbag2_%Y_%m_%d-%H_%M_%S')
            args.record.mkdir(parents=True, exist_ok=True)
            print(f'bringup: recording to {bag}', flush=True)
            self._start('bag_record', ['-o', str(bag)] + (
                ['--ros-args', '-r', f'__ns:={ns}'] if ns else []))

    def _start(self, name: str, args: list[str], again: bool = False) -> None:
        self.commands[name] = args
        log = (self.args.log_dir / f'{name}.log').open('a' if again else 'w')
        if again:
            log.write('--- started again by bringup ---\n')
            log.flush()
        # A session of its own: Ctrl-C reaches bringup alone, which stops the graph in order.
        self.procs.append((name, subprocess.Popen(
            [str(executables_dir() / name), *args], stdout=log, stderr=subprocess.STDOUT,
            start_new_session=True)))

    def _wait_for_paths(self, paths: Sequence[str], timeout: float = 15.0) -> None:
        deadline = time.monotonic() + timeout
        while not all(Path(p).exists() for p in paths):
            if time.monotonic() > deadline or self.dead():
                raise RuntimeError(f'the simulator did not open {paths}; see {self.args.log_dir}')
            time.sleep(0.05)

    def process(self, name: str) -> subprocess.Popen:
        """The (latest) process of a node."""
        return [p for n, p in self.procs if n == name][-1]

    def restart(self, name: str) -> None:
        """Start a node again with the command line it had (after it was killed)."""
        old = self.process(name)
        if old.poll() is None:
            old.kill()
        old.wait()
        self.procs = [(n, p) for n, p in self.procs if p is not old]
        self._start(name, self.commands[name], again=True)

    def dead(self) -> list[str]:
        """Names of the processes that have exited."""
        return [name for name, p in self.procs if p.poll() is not None]

    def stop(self) -> None:
        """Stop the nodes in a safe order: controller, bridge, recorder, driver, simulator."""
        # The recorder goes after the controller and the bridge, so that their last zero
        # command is in the bag.
        order = ['configuration_controller', 'plc_bridge', 'bag_record', 'nav200_driver',
                 'plant_simulator']
        for name in order:
            for proc_name, proc in self.procs:
                if proc_name == name and proc.poll() is None:
                    proc.send_signal(signal.SIGINT)
                    try:
                        proc.wait(timeout=10.0)
                    except subprocess.TimeoutExpired:
                        proc.kill()
                        proc.wait()


class Observer:
    """Watches the graph's topics: poses, commands, feedback, the truth and the status."""

    def __init__(self, node: Node, ns: str, joints: DriveJoints) -> None:
        prefix = f'{ns.rstrip("/")}/' if ns else ''
        self.node = node
        self.joints = joints
        self.trace = Trace()
        self.status: DiagnosticStatus | None = None
        self.modes_seen: set[str] = set()
        self.pose: PoseStamped | None = None
        self.true_pose: tuple[float, float, float] | None = None
        self.feedback = (0.0, 0.0)
        self.command = (0.0, 0.0)
        self.t0 = time.monotonic()
        node.create_subscription(PoseStamped, f'{prefix}pose', self._on_pose,
                                 qos_profile_sensor_data)
        node.create_subscription(PoseStamped, f'{prefix}sim/true_pose', self._on_true,
                                 qos_profile_sensor_data)
        node.create_subscription(JointState, f'{prefix}drive_command', self._on_command, 10)
        node.create_subscription(JointState, f'{prefix}drive_feedback', self._on_feedback,
                                 qos_profile_sensor_data)
        node.create_subscription(DiagnosticStatus, f'{prefix}controller_status',
                                 self._on_status, 10)
        self.goal_pub = node.create_publisher(PoseStamped, f'{prefix}goal_pose',
                                              QoSProfile(depth=10))

    def _on_pose(self, msg: PoseStamped) -> None:
        self.pose = msg
        t = self.trace
        t.t.append(time.monotonic() - self.t0)
        t.measured.append(planar_pose(msg))
        t.true_pose.append(self.true_pose or planar_pose(msg))
        t.v_d.append(self.command[0])
        t.delta_d.append(self.command[1])
        t.v.append(self.feedback[0])
        t.delta.append(self.feedback[1])
        t.mode.append(self.status.message if self.status else '')
        t.nav.append(None)

    def _on_true(self, msg: PoseStamped) -> None:
        self.true_pose = planar_pose(msg)

    def _on_command(self, msg: JointState) -> None:
        with contextlib.suppress(JointStateRefused):      # the bridge reports refusals
            self.command = read_drive_command(self.joints, msg)

    def _on_feedback(self, msg: JointState) -> None:
        with contextlib.suppress(JointStateRefused):
            state = read_drive_feedback(self.joints, msg)
            self.feedback = (state.v, state.delta)

    def _on_status(self, msg: DiagnosticStatus) -> None:
        self.status = msg
        self.modes_seen.add(self.values()['mode'])

    def values(self) -> dict[str, str]:
        """The key values of the last controller_status."""
        return {kv.key: kv.value for kv in self.status.values} if self.status else {}


def goal_listeners_ready(node: Node, observer: Observer, recording: object) -> bool:
    """The controller and, when recording, the recorder have matched `goal_pose`.

    The goal is volatile: one sent before the recorder subscribes is missing from the bag,
    and its offline replay then differs from the run.
    """
    wanted = {'configuration_controller', *(['bag_record'] if recording else [])}
    topic = observer.goal_pub.topic_name
    names = {info.node_name for info in node.get_subscriptions_info_by_topic(topic)}
    return wanted <= names and observer.goal_pub.get_subscription_count() >= len(wanted)


def drive_to_goal(node: Node, graph: Graph, observer: Observer, args: argparse.Namespace,
                  stop: threading.Event) -> int:
    """Send the goal once poses flow and wait for the outcome.

    Returns 0 once it is reached, 1 on a fault, refusal or timeout, 130 on Ctrl-C.
    """
    deadline = time.monotonic() + 30.0
    while observer.pose is None or not goal_listeners_ready(node, observer, args.record):
        if stop.is_set():
            return 130
        if time.monotonic() > deadline or graph.dead():
            print(f'bringup: no poses (exited: {graph.dead()}); logs in {args.log_dir}',
                  file=sys.stderr)
            return 1
        rclpy.spin_once(node, timeout_sec=0.05)
    x, y, theta = args.goal
    observer.goal_pub.publish(goal_message(x, y, theta, 'map', node))
    print(f'bringup: goal ({x}, {y}, {theta}) sent', flush=True)
    deadline = time.monotonic() + args.timeout
    accepted = False
    while time.monotonic() < deadline:
        if stop.is_set():
            return 130
        rclpy.spin_once(node, timeout_sec=0.05)
        values = observer.values()
        accepted = accepted or int(values.get('goals_accepted', 0)) > 0
        if graph.dead():
            print(f'bringup: {graph.dead()} exited; logs in {args.log_dir}', file=sys.stderr)
            return 1
        if not accepted:
            continue
        if values.get('mode') == 'reached':
            return report(observer, args)
    print(f'bringup: not reached within {args.timeout:g} s '
          f'(last status: {observer.status.message if observer.status else None})',
          file=sys.stderr)
    return 1


def report(observer: Observer, args: argparse.Namespace) -> int:
    """Print the final errors (and draw the plot); the exit code of the run."""
    gx, gy, gtheta = args.goal
    values = observer.values()
    x, y, theta = observer.true_pose or planar_pose(observer.pose)
    print(f"bringup: reached after {observer.trace.t[-1]:.1f} s; controller's error "
          f"{float(values['distance_error']):.4f} m, {float(values['heading_error']):.4f} rad")
    if observer.true_pose is not None:
        print(f'bringup: true final pose ({x:.4f}, {y:.4f}, {theta:.4f}): error '
              f'{math.hypot(x - gx, y - gy):.4f} m, {abs(wrap_angle(gtheta - theta)):.4f} rad')
    if args.plot is not None:
        plot(observer, args, reached=True)
    return 0


def plot(observer: Observer, args: argparse.Namespace, reached: bool) -> None:
    """Draw the run into `args.plot`."""
    from forklift_nav.tools.plots import plot_runs
    gx, gy, gtheta = args.goal
    x, y, theta = observer.true_pose or planar_pose(observer.pose)
    args.plot.parent.mkdir(parents=True, exist_ok=True)
    result = ScenarioResult(
        start=tuple(args.start), goal=tuple(args.goal), law='node graph',
        final_pose=(x, y, theta), reached=reached, time_to_goal=observer.trace.t[-1],
        path_length=math.nan, direction_switches=0, final_xy_error=math.hypot(x - gx, y - gy),
        final_yaw_error=abs(wrap_angle(gtheta - theta)), trace=observer.trace)
    plot_runs([result], args.plot, title='the node graph over DDS and serial links')
    print(f'bringup: plot written to {args.plot}')


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of `ros2 run forklift_nav bringup`."""
    parser = build_parser()
    args = parser.parse_args(argv)
    drill = check_drill(parser, args)
    if not args.real:       # a demo never reaches a real truck on the same network
        os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    init(signal_handler_options=SignalHandlerOptions.NO)
    stop = stop_on_signals()
    node = rclpy.create_node('bringup')
    joints = DriveJoints.from_params(CONTROLLER.resolve(args.params_file))
    observer = Observer(node, args.namespace, joints)
    graph = None
    try:
        graph = Graph(args)
        if args.goal is None:
            while not graph.dead() and not stop.is_set():
                rclpy.spin_once(node, timeout_sec=0.2)
            if stop.is_set():
                return 130
            print(f'bringup: {graph.dead()} exited; logs in {args.log_dir}', file=sys.stderr)
            return 1
        if drill is not None:
            code = run_drill(node, graph, observer, args, drill, stop, lambda: (
                observer.pose is not None and goal_listeners_ready(node, observer, args.record)))
            if args.plot is not None and observer.trace.t:
                plot(observer, args, reached=observer.values().get('mode') == 'reached')
            return code
        return drive_to_goal(node, graph, observer, args, stop)
    except RuntimeError as exc:
        print(f'bringup: {exc}', file=sys.stderr)
        return 1
    finally:
        if graph is not None:
            graph.stop()
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())
