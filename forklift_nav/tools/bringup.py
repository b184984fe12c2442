"""`bringup`: the whole node graph in one command (what the launch file does where there is one).

    bringup [--params-file F] [--namespace NS] [--real] [--start X Y THETA]
            [--goal X Y THETA [--timeout S] [--plot FILE.png]] [--record DIR]
            [--log-dir DIR] [--startup-timeout S] [--keystore DIR]
            [--drill FILE.yaml [--drill-report FILE.json]]

By default it starts `plant_simulator` (hardware mode: NAV200 and PLC emulators on ptys),
`nav200_driver` and `plc_bridge` on those ptys, and `configuration_controller`; with `--real`
it leaves the simulator out and the driver and bridge open the ports of the params file. Each
run gets a new log directory `<log-dir>/<date>-<time>` and, with `--record DIR`, a bag
`DIR/rosbag2_<date>-<time>` of the same name (so the newest sorts last) from `bag_record`.

Every node must show it is up within `--startup-timeout` (its first message; the controller
and the recorder subscribed to `goal_pose`, which is volatile, so that the bag holds the
goal); one that is not is named on the console with the end of its log, and bringup stops
(exit 1). With `--goal` it then sends the goal, prints the mode, the distance to go and the
speed once a second, times from the goal, and on `reached` prints the final error (from
`sim/true_pose` when simulated), optionally draws the run, and stops; without it runs until
Ctrl-C. It stops the graph in an order that leaves the truck commanded to zero: the
controller first (a zero-speed command), then the bridge (a last zero frame with enable off),
then the recorder and the rest.

Every node, bringup's own too, runs in its enclave `<namespace>/<node>`. With `--keystore DIR`
(or ROS_SECURITY_ENABLE=true and ROS_SECURITY_KEYSTORE=DIR set) the graph runs under SROS2:
bringup sets ROS_SECURITY_ENABLE=true, ROS_SECURITY_STRATEGY=Enforce and ROS_SECURITY_KEYSTORE,
and first checks every enclave it will start as Fast DDS will (`sros2_keystore.verify_keystore`),
so that a keystore the nodes cannot start under is one line, not a graph that does not come up.

With `--drill FILE.yaml` (simulated, with `--goal`, without security) it injects the file's
faults on time and prints their measured figures (`forklift_nav.tools.drill`, `drill_run`,
`drill_figures`). A bad command line (a drill file, a params file, a number that is not
finite, a keystore) is refused with one line and exit code 2 before any process starts.
"""
from __future__ import annotations

import argparse
from collections.abc import Sequence
import math
import os
from pathlib import Path
import sys
import threading
import time
from typing import Any

import rclpy
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
import yaml

from forklift_nav.core.drive_joints import DriveJoints
from forklift_nav.core.geometry import wrap_angle
from forklift_nav.core.parameters import CONTROLLER
from forklift_nav.core.supervisor import Supervisor
from forklift_nav.nav200.parameters import NAV200_DRIVER
from forklift_nav.params.params_file import default_params_file
from forklift_nav.plc.parameters import PLC_BRIDGE
from forklift_nav.ros.messages import planar_pose
from forklift_nav.ros.node_main import init, stop_on_signals
from forklift_nav.sim.parameters import PLANT_SIMULATOR
from forklift_nav.tools.cli import OneLineParser
from forklift_nav.tools.drill import Drill, DrillError, load_drill
from forklift_nav.tools.drill_run import run_drill
from forklift_nav.tools.graph_observer import Observer
from forklift_nav.tools.graph_spec import graph
from forklift_nav.tools.send_goal import goal_message
from forklift_nav.tools.sros2_keystore import domain_id, enforce_environment, verify_keystore
from forklift_nav.tools.sros2_policy import BRINGUP, enclave_path, normalize_namespace
from forklift_nav.tools.truck_graph import Graph, new_run_dir, run_name, waiting_for

# What a drill may kill or pause: the graph's nodes but the truck (plant_simulator) and the
# recorder (a restart would need a new bag).
DRILL_NODES = ('nav200_driver', 'plc_bridge', 'configuration_controller')
SCHEMAS = (PLANT_SIMULATOR, NAV200_DRIVER, PLC_BRIDGE, CONTROLLER)
PROGRESS_PERIOD = 1.0         # [s] between progress lines during the drive


def build_parser() -> argparse.ArgumentParser:
    """The command line of `bringup`."""
    parser = OneLineParser(prog='bringup', description=__doc__.splitlines()[0])
    parser.add_argument('--params-file', type=Path, default=None)
    parser.add_argument('--namespace', default='', help='e.g. /truck1')
    parser.add_argument('--real', action='store_true', help='real NAV200 and PLC, no simulator')
    parser.add_argument('--start', nargs=3, type=float, default=(3.0, 3.0, 0.0),
                        metavar=('X', 'Y', 'THETA'), help='simulated start pose')
    parser.add_argument('--goal', nargs=3, type=float, metavar=('X', 'Y', 'THETA'))
    parser.add_argument('--timeout', type=float, default=90.0,
                        help='[s] from the goal to reaching it')
    parser.add_argument('--plot', type=Path, help='draw the run (with --goal)')
    parser.add_argument('--record', type=Path, metavar='DIR',
                        help='record the run as a new bag DIR/rosbag2_<date>-<time>')
    parser.add_argument('--log-dir', type=Path, default=Path('out/logs'),
                        help="each run's node logs go to a new DIR/<date>-<time>")
    parser.add_argument('--startup-timeout', type=float, default=30.0, metavar='S',
                        help='[s] for every node to come up')
    parser.add_argument('--keystore', type=Path, metavar='DIR',
                        help='run under SROS2 (Enforce) with this keystore (sros2_keystore)')
    parser.add_argument('--drill', type=Path, metavar='FILE.yaml',
                        help='inject the faults of a drill file (simulated, with --goal)')
    parser.add_argument('--drill-report', type=Path, metavar='FILE.json',
                        help="write the drill's figures as JSON")
    return parser


def check_numbers(parser: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """Poses finite, times positive; a refusal exits with one line and code 2."""
    for option in ('start', 'goal'):
        pose = getattr(args, option)
        for name, value in zip(('X', 'Y', 'THETA'), pose or (), strict=False):
            if not math.isfinite(value):
                parser.error(f'--{option} {" ".join(f"{v:g}" for v in pose)}: {name} must be a '
                             f'finite number, not {value:g}')
    for option in ('timeout', 'startup_timeout'):
        value = getattr(args, option)
        if not (math.isfinite(value) and value > 0.0):
            parser.error(f'--{option.replace("_", "-")} must be a positive number of '
                         f'seconds, not {value:g}')


def check_outputs(parser: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """`--plot` with `--goal` and a known image type; directories that can be directories."""
    if args.plot is not None:
        from forklift_nav.tools.plots import FORMATS
        if args.goal is None:
            parser.error('--plot needs --goal (it draws the drive to the goal)')
        if args.plot.suffix.lower() not in FORMATS:
            parser.error(f'--plot {args.plot}: the name must end in {", ".join(FORMATS)}')
    for option in ('record', 'log_dir'):
        path = getattr(args, option)
        if path is not None and path.exists() and not path.is_dir():
            parser.error(f'--{option.replace("_", "-")} {path}: exists and is not a directory')


def check_params_file(parser: argparse.ArgumentParser,
                      args: argparse.Namespace) -> dict[str, Any]:
    """The controller's values from the params file, every node's checked; else exit 2.

    The same checks as the nodes make when they start, so that a bad value is one line here
    rather than a node that does not come up.
    """
    path = args.params_file
    where = f'--params-file {path}' if path is not None else str(default_params_file())
    if path is not None:
        try:
            data = yaml.safe_load(path.read_text())
        except OSError as exc:
            parser.error(f'{where}: cannot read it ({exc.strerror})')
        except (yaml.YAMLError, UnicodeDecodeError) as exc:
            mark = getattr(exc, 'problem_mark', None)
            at = f' at line {mark.line + 1}' if mark is not None else ''
            parser.error(f'{where}: not YAML ({getattr(exc, "problem", None) or exc}{at})')
        if not isinstance(data, dict):
            parser.error(f'{where}: not a ROS 2 params file (a mapping of node names to '
                         'ros__parameters)')
    try:
        values = {s.node: s.resolve(path, args.namespace) for s in SCHEMAS}
        controller = values[CONTROLLER.node]
        Supervisor.from_params(controller)
        DriveJoints.from_params(controller)
    except (ValueError, TypeError, AttributeError) as exc:  # ParamError is a ValueError
        # AttributeError, TypeError: a section that is not a mapping.
        text = str(exc)
        parser.error(text if str(path) in text else f'{where}: {text}')
    return controller


def check_security(parser: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """`args.keystore` from the command line or the environment, its enclaves verified.

    The enclaves are those bringup starts: the graph's nodes, the recorder, bringup's own.
    A keystore they cannot start under exits with one line and code 2.
    """
    if args.keystore is None and os.environ.get('ROS_SECURITY_ENABLE') == 'true':
        if not os.environ.get('ROS_SECURITY_KEYSTORE'):
            parser.error('ROS_SECURITY_ENABLE=true without ROS_SECURITY_KEYSTORE: give '
                         '--keystore DIR')
        args.keystore = Path(os.environ['ROS_SECURITY_KEYSTORE'])
    if args.keystore is None:
        return
    nodes = [*(spec.executable for spec in graph(not args.real, args.namespace)), BRINGUP,
             *(['bag_record'] if args.record is not None else [])]
    try:
        ns = normalize_namespace(args.namespace)
        problems = verify_keystore(args.keystore, [enclave_path(ns, n) for n in nodes],
                                   domain_id())
    except ValueError as exc:
        parser.error(str(exc))
    if problems:
        more = f' (and {len(problems) - 1} more)' if len(problems) > 1 else ''
        parser.error(f'--keystore {args.keystore}: {problems[0]}{more}; see '
                     f'sros2_keystore --keystore {args.keystore} --verify')


def check_drill(parser: argparse.ArgumentParser, args: argparse.Namespace) -> Drill | None:
    """The drill of the command line, checked; a refusal exits with one line and code 2."""
    if args.drill is None:
        if args.drill_report is not None:
            parser.error('--drill-report needs --drill')
        return None
    if args.real:
        parser.error('--drill runs on the simulated graph, not with --real')
    if args.keystore is not None:
        # A drill sets other nodes' parameters and lets a stranger join: no enclave may.
        parser.error('--drill runs without DDS security, not with a keystore')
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


def wait_until_up(node: Node, graph: Graph, observer: Observer, args: argparse.Namespace,
                  stop: threading.Event) -> int | None:
    """Spin until every node is up: None; 1 (after saying which are not) or 130 on Ctrl-C."""
    began = time.monotonic()
    deadline = began + args.startup_timeout
    while waiting := waiting_for(node, graph, observer):
        if stop.is_set():
            return 130
        if time.monotonic() > deadline or graph.dead():
            for line in graph.not_up(waiting, args.startup_timeout):
                print(f'bringup: {line}', file=sys.stderr)
            return 1
        rclpy.spin_once(node, timeout_sec=0.05)
    print(f'bringup: {", ".join(graph.names())} up after {time.monotonic() - began:.1f} s',
          flush=True)
    return None


def progress(observer: Observer, goal: Sequence[float]) -> str:
    """One console line on the drive: time from the goal, mode, distance to go, speed."""
    x, y, _ = planar_pose(observer.pose)
    mode = observer.values().get('mode', '?')
    return (f'bringup: {observer.now():5.1f} s  {mode:<16}  '
            f'{math.hypot(goal[0] - x, goal[1] - y):6.2f} m to go  '
            f'{observer.feedback[0]:+5.2f} m/s')


def drive_to_goal(node: Node, graph: Graph, observer: Observer, args: argparse.Namespace,
                  stop: threading.Event) -> tuple[int, str]:
    """Send the goal and wait for the outcome, showing progress once a second.

    Returns (exit code, outcome): 0 once it is reached, 1 on a fault, refusal or timeout, 130
    on Ctrl-C.
    """
    x, y, theta = args.goal
    observer.start()
    observer.goal_pub.publish(goal_message(x, y, theta, 'map', node))
    print(f'bringup: goal ({x}, {y}, {theta}) sent', flush=True)
    accepted = False
    shown = 0.0
    while (t := observer.now()) < args.timeout:
        if stop.is_set():
            return 130, f'interrupted after {t:.1f} s'
        rclpy.spin_once(node, timeout_sec=0.05)
        accepted = accepted or observer.goals_accepted > 0
        if graph.dead():
            print(f'bringup: {graph.dead()} exited; logs in {graph.log_dir}', file=sys.stderr)
            return 1, f'{", ".join(graph.dead())} exited after {t:.1f} s'
        if t >= shown + PROGRESS_PERIOD:
            shown += PROGRESS_PERIOD
            print(progress(observer, args.goal), flush=True)
        if accepted and observer.mode == 'reached':
            return report(observer, args)
    last = observer.status.message if observer.status else None
    print(f'bringup: not reached within {args.timeout:g} s (last status: {last})',
          file=sys.stderr)
    return 1, f'not reached within {args.timeout:g} s ({last})'


def final_errors(observer: Observer, goal: Sequence[float]) -> tuple[float, float]:
    """(distance, |heading|) errors of the last true pose (else the measured one) [m], [rad]."""
    x, y, theta = observer.true_pose or planar_pose(observer.pose)
    return math.hypot(x - goal[0], y - goal[1]), abs(wrap_angle(goal[2] - theta))


def report(observer: Observer, args: argparse.Namespace) -> tuple[int, str]:
    """Print the final errors; (exit code, outcome) of a reached goal."""
    values = observer.values()
    t = observer.now()
    print(f"bringup: reached after {t:.1f} s; controller's error "
          f"{float(values['distance_error']):.4f} m, {float(values['heading_error']):.4f} rad")
    xy, yaw = final_errors(observer, args.goal)
    if observer.true_pose is not None:
        x, y, theta = observer.true_pose
        print(f'bringup: true final pose ({x:.4f}, {y:.4f}, {theta:.4f}): error '
              f'{xy:.4f} m, {yaw:.4f} rad')
    return 0, f'reached after {t:.1f} s, error {xy:.4f} m, {yaw:.4f} rad'


def plot(observer: Observer, args: argparse.Namespace, outcome: str) -> None:
    """Draw the run into `args.plot`, titled with its start, goal and outcome."""
    from forklift_nav.tools.plots import runs_figure, save
    gx, gy, gtheta = args.goal
    sx, sy, stheta = args.start
    start = 'real truck' if args.real else f'start ({sx:g}, {sy:g}, {stheta:g})'
    args.plot.parent.mkdir(parents=True, exist_ok=True)
    final = observer.true_pose or planar_pose(observer.pose)
    save(runs_figure([('node graph', observer.trace, final)], tuple(args.goal),
                     title=f'bringup: {start} to goal ({gx:g}, {gy:g}, {gtheta:g}): {outcome}'),
         args.plot)
    print(f'bringup: plot written to {args.plot}')


def check_args(argv: Sequence[str] | None) -> tuple[argparse.Namespace, Drill | None,
                                                    dict[str, Any]]:
    """The command line, checked before anything starts: (args, drill, controller values)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    check_numbers(parser, args)
    check_outputs(parser, args)
    controller = check_params_file(parser, args)
    drill = check_drill(parser, args)
    check_security(parser, args)
    return args, drill, controller


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of `ros2 run forklift_nav bringup`."""
    args, drill, controller = check_args(argv)
    if not args.real:       # a demo never reaches a real truck on the same network
        os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    # What the graph was asked for, before `init` turns LOCALHOST into its UDP profile: a
    # drill's stranger joins on it.
    args.discovery_range = os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE', '')
    name = run_name()
    args.log_dir = new_run_dir(args.log_dir, name)
    print(f'bringup: logs in {args.log_dir}', flush=True)
    if args.keystore is not None:       # for bringup's node and every node it starts
        os.environ.update(enforce_environment(args.keystore.resolve()))
    ns = args.namespace.rstrip('/')
    init(['bringup', '--ros-args', '--enclave', enclave_path(ns, BRINGUP)],
         signal_handler_options=SignalHandlerOptions.NO)
    stop = stop_on_signals()
    node = rclpy.create_node(BRINGUP, namespace=ns or '/')
    observer = Observer(node, args.namespace, DriveJoints.from_params(controller),
                        simulated=not args.real)
    graph = None
    try:
        graph = Graph(args, name)
        code = wait_until_up(node, graph, observer, args, stop)
        if code is not None:
            return code
        if args.goal is None:
            return run_until_stopped(node, graph, stop)
        if drill is not None:
            return drill_to_goal(node, graph, observer, args, drill, stop)
        code, outcome = drive_to_goal(node, graph, observer, args, stop)
        if args.plot is not None and observer.trace.t:
            plot(observer, args, outcome)
        return code
    except RuntimeError as exc:
        for line in str(exc).splitlines():
            print(f'bringup: {line}', file=sys.stderr)
        return 1
    finally:
        if graph is not None:
            graph.stop()
        node.destroy_node()
        rclpy.try_shutdown()


def run_until_stopped(node: Node, graph: Graph, stop: threading.Event) -> int:
    """Without a goal: spin until Ctrl-C (130) or a node exits (1)."""
    print('bringup: running; Ctrl-C stops the graph', flush=True)
    while not graph.dead() and not stop.is_set():
        rclpy.spin_once(node, timeout_sec=0.2)
    if stop.is_set():
        return 130
    print(f'bringup: {graph.dead()} exited; logs in {graph.log_dir}', file=sys.stderr)
    return 1


def drill_to_goal(node: Node, graph: Graph, observer: Observer, args: argparse.Namespace,
                  drill: Drill, stop: threading.Event) -> int:
    """`run_drill` (which sends the goal); the plot of the run with `--plot`."""
    code = run_drill(node, graph, observer, args, drill, stop,
                     lambda: not waiting_for(node, graph, observer))
    if args.plot is not None and observer.trace.t:
        reached = observer.mode == 'reached'
        plot(observer, args, f'drill {args.drill.name}: '
             f'{"reached" if reached else "not reached"} (exit {code})')
    return code



if __name__ == '__main__':
    sys.exit(main())
