"""One truck's node graph as `bringup` runs it: its processes and what bringup watches of it.

`Graph` starts the nodes (each logging into the run's directory, named by `run_name` and made
by `new_run_dir`; the recorder into a new bag), names a node that does not come up with the
end of its log, and stops them in a safe order. `waiting_for` says which nodes have not shown
yet that they are up, from what the `forklift_nav.tools.graph_observer.Observer` has heard.
"""
from __future__ import annotations

import argparse
from collections.abc import Sequence
import contextlib
from datetime import datetime
from pathlib import Path
import signal
import subprocess
import sys
import time

from rclpy.node import Node
import yaml

from forklift_nav.params.params_file import default_params_file
from forklift_nav.tools.graph_observer import Observer
from forklift_nav.tools.graph_spec import graph, sim_ports, SIMULATOR
from forklift_nav.tools.sros2_policy import enclave_path

DRILL_TRUE_POSE_RATE = 50.0   # [Hz] sim/true_odom in a drill: 0.1 s acceleration windows
RUN_NAME = '%Y_%m_%d-%H_%M_%S'  # a run's log directory, and its bag after 'rosbag2_'
LOG_TAIL = 8                  # lines of a stalled node's log shown on the console


def executables_dir() -> Path:
    """Where the package's executables are.

    Beside this one (colcon's lib/forklift_nav, or the venv's bin), else beside the
    interpreter.
    """
    beside = Path(sys.argv[0]).resolve().parent
    return beside if (beside / 'plant_simulator').exists() else Path(sys.executable).parent


def write_run_params(path: Path, namespace: str,
                     per_node: dict[str, dict[str, object]]) -> Path:
    """A params file that gives each node this run's values by its fully qualified name.

    Given after the shipped file, its keys are new ones and come last, so they beat the
    shipped wildcard entries (`/**`, `/**/<node>`): rcl keeps a key where it first appeared
    and rclpy applies the matching keys in that order. A `-p name:=value` goes into `/**` and
    would lose (docs/truck.md, params files).
    """
    ns = namespace.rstrip('/')
    path.write_text(yaml.safe_dump({f'{ns}/{node}': {'ros__parameters': values}
                                    for node, values in per_node.items()}))
    return path


def run_name(now: datetime | None = None) -> str:
    """A run's name: its start time, so that names sort as the runs started."""
    return (now or datetime.now()).strftime(RUN_NAME)


def free_path(parent: Path, name: str) -> Path:
    """`parent/name`, or `parent/name_2`, `_3`, ... if taken (runs started in one second).

    The suffix sorts after the bare name and before the next second's.
    """
    path, k = parent / name, 1
    while path.exists():
        k += 1
        path = parent / f'{name}_{k}'
    return path


def new_run_dir(parent: Path, name: str) -> Path:
    """A new directory for one run's logs under `parent`."""
    parent.mkdir(parents=True, exist_ok=True)
    while True:
        path = free_path(parent, name)
        with contextlib.suppress(FileExistsError):    # another bringup took it just now
            path.mkdir()
            return path


def log_tail(path: Path, lines: int = LOG_TAIL) -> list[str]:
    """The last lines of a log file (or why there are none)."""
    try:
        text = path.read_text(errors='replace').splitlines()
    except OSError:
        return ['(no log file)']
    return text[-lines:] or ['(nothing logged)']


class Graph:
    """The node processes of one truck; `stop()` ends them in a safe order.

    The nodes log into `args.log_dir` (bringup's `main` makes it new for each run); with
    `args.record` the recorder writes a new bag `rosbag2_<name>` under it.
    """

    def __init__(self, args: argparse.Namespace, name: str | None = None) -> None:
        self.args = args
        self.log_dir: Path = args.log_dir
        ns = args.namespace.rstrip('/')
        specs = graph(not args.real, ns)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        ports = sim_ports(ns)
        self.links = (ports['nav200'], ports['plc'])
        per_node = {spec.executable: dict(spec.overrides) for spec in specs if spec.overrides}
        if not args.real:
            x, y, theta = args.start
            per_node[SIMULATOR]['start'] = {'x': x, 'y': y, 'theta': theta}
            if getattr(args, 'drill', None) is not None:
                per_node[SIMULATOR]['true_pose_rate'] = DRILL_TRUE_POSE_RATE
        run_file = write_run_params(self.log_dir / 'bringup_params.yaml', ns, per_node)
        ros = ['--ros-args', '--params-file', str(args.params_file or default_params_file()),
               '--params-file', str(run_file)] + (['-r', f'__ns:={ns}'] if ns else [])
        self.namespace = ns
        self.procs: list[tuple[str, subprocess.Popen]] = []
        self.commands: dict[str, list[str]] = {}
        self.bag: Path | None = None
        try:
            for spec in specs:
                self._start(spec.executable, ros)
                if spec.executable == SIMULATOR:      # the others open its ptys
                    self._wait_for_paths(self.links, args.startup_timeout)
            if args.record is not None:
                args.record.mkdir(parents=True, exist_ok=True)
                self.bag = free_path(args.record, f'rosbag2_{name or run_name()}')
                print(f'bringup: recording to {self.bag}', flush=True)
                self._start('bag_record', ['-o', str(self.bag), '--ros-args'] + (
                    ['-r', f'__ns:={ns}'] if ns else []))
        except BaseException:
            self.stop()          # what did start (a caller holds no Graph to stop)
            raise

    def _start(self, name: str, args: list[str], again: bool = False) -> None:
        """Start a node; every node runs in its own enclave (used where security is on)."""
        if not again:
            args = [*args, '--enclave', enclave_path(self.namespace, name)]
        self.commands[name] = args
        log = self.log_path(name).open('a' if again else 'w')
        if again:
            log.write('--- started again by bringup ---\n')
            log.flush()
        # A session of its own: Ctrl-C reaches bringup alone, which stops the graph in order.
        self.procs.append((name, subprocess.Popen(
            [str(executables_dir() / name), *args], stdout=log, stderr=subprocess.STDOUT,
            start_new_session=True)))

    def _wait_for_paths(self, paths: Sequence[str], timeout: float) -> None:
        deadline = time.monotonic() + timeout
        while not all(Path(p).exists() for p in paths):
            if time.monotonic() > deadline or self.dead():
                raise RuntimeError('\n'.join(self.not_up(
                    {'plant_simulator': f'did not open {", ".join(paths)}'}, timeout)))
            time.sleep(0.05)

    def log_path(self, name: str) -> Path:
        """The log file of a node."""
        return self.log_dir / f'{name}.log'

    def names(self) -> list[str]:
        """The nodes of the graph, in the order they were started."""
        return list(self.commands)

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

    def not_up(self, waiting: dict[str, str], timeout: float) -> list[str]:
        """Console lines on nodes that did not come up: why, whether running, their log's end.

        `waiting` says what is missing of each; an exited node is named even without it.
        """
        stalled = {**waiting, **{n: waiting.get(n, 'exited') for n in self.dead()}}
        lines = [f'the graph did not come up within {timeout:g} s: '
                 f'{", ".join(stalled)} not up; logs in {self.log_dir}']
        for name, why in stalled.items():
            code = self.process(name).poll()
            state = 'still running' if code is None else f'exited with code {code}'
            lines.append(f'{name}: {why} ({state}); the end of {self.log_path(name)}:')
            lines += [f'    {line}' for line in log_tail(self.log_path(name))]
        return lines

    def stop(self) -> None:
        """Stop the nodes in a safe order, the controller first and the simulator last."""
        # The recorder goes after the controller and the bridge, so that their last zero
        # command is in the bag.
        order = ['forklift_visualizer', 'configuration_controller', 'plc_bridge', 'bag_record',
                 'nav200_driver', 'plant_simulator']
        for name in order:
            for proc_name, proc in self.procs:
                if proc_name == name:
                    interrupt(proc, 10.0)


def interrupt(proc: subprocess.Popen, timeout: float) -> None:
    """Stop a process as Ctrl-C does (a node stops the truck first); kill it after `timeout` s."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def waiting_for(node: Node, graph: Graph, observer: Observer) -> dict[str, str]:
    """What each node of the graph has not shown yet to be up ({} once all are).

    The controller and the recorder must have matched `goal_pose`: the goal is volatile, and
    one sent before the recorder subscribes is missing from the bag, whose offline replay
    then differs from the run.
    """
    topic = observer.goal_pub.topic_name
    goal_readers = {info.node_name for info in node.get_subscriptions_info_by_topic(topic)}
    signs = {'plant_simulator': ('sim/true_pose' in observer.heard, 'no sim/true_pose yet'),
             'nav200_driver': ('pose' in observer.heard, 'no pose yet'),
             'plc_bridge': ('drive_feedback' in observer.heard, 'no drive_feedback yet'),
             'configuration_controller': ('configuration_controller' in goal_readers,
                                          'not subscribed to goal_pose yet'),
             'bag_record': ('bag_record' in goal_readers, 'not subscribed to goal_pose yet'),
             'forklift_visualizer': (node.count_publishers(
                 topic.removesuffix('goal_pose') + 'markers') > 0, 'no markers publisher yet')}
    waiting = {name: why for name, (up, why) in signs.items()
               if name in graph.names() and not up}
    readers = len({'configuration_controller', 'bag_record'} & set(graph.names()))
    if not waiting and observer.goal_pub.get_subscription_count() < readers:
        # Seen in the graph but not matched by our publisher yet: a goal now could be lost.
        waiting = {n: 'goal_pose subscription not matched yet' for n in
                   ('configuration_controller', 'bag_record') if n in graph.names()}
    return waiting

