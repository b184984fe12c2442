"""A fault drill on the simulated graph: the faults injected on time, the run recorded.

`run_drill` sends the goal, injects each fault of the drill at its `at` (s after the goal) and
undoes it after its duration, records the truth (`sim/true_odom`), the alarms and the modes
(`DrillRecorder`, which bringup's `graph_observer.Observer` hands them to, timed on its clock
from the goal), and ends the run once it is decided: `reached` after the last transient fault
was undone, or, with a persistent fault, the truck standing for `STAND_HOLD` after the last
onset (or a `reached` it must not report, or the timeout). It prints the figures of
`forklift_nav.tools.drill_figures` and writes them as JSON with `--drill-report`.

How each fault is made: pose_freeze and pose_offset through plant_simulator's `drill.*`
parameters (SetParametersAtomically: an offset's three values and its ramp at once; a fault
`at: standing` when the controller's status first says it stands in its final approach),
pose_rate through nav200_driver's `rate` and plant_simulator's `drill.pose_rate` (the driver
polls and the emulated scan head makes fixes at that rate; both back to their start values
after), the unplugs through plant_simulator's `~/nav200_connected` and `~/plc_connected`, kill
and pause with SIGKILL (then a restart with the same command line: a restarted driver opens the
same pty again) and SIGSTOP/SIGCONT. A restarted controller has forgotten the goal; it is sent
again, as a fleet manager would. A join starts `forklift_nav.tools.graph_joiner` (a stranger's
participant that comes and goes, on the range the graph was asked for and rmw's own
transports), a CPU load `processes` busy loops; both are stopped when the fault ends, and at the
end of the run whatever happens.
"""
from __future__ import annotations

import argparse
from collections.abc import Callable
from dataclasses import replace
import json
import math
import signal
import subprocess
import sys
import threading
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.srv import SetParameters, SetParametersAtomically
import rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_srvs.srv import SetBool

from forklift_nav.core.geometry import quaternion_to_yaw
from forklift_nav.core.health import ERROR
from forklift_nav.nav200.parameters import NAV200_DRIVER
from forklift_nav.tools import graph_joiner
from forklift_nav.tools.drill import Drill, STANDS
from forklift_nav.tools.drill_figures import (
    Alarm,
    figures,
    Injection,
    Record,
    Sample,
    STAND_SPEED,
    table,
)
from forklift_nav.tools.graph_observer import Observer
from forklift_nav.tools.send_goal import goal_message

STAND_HOLD = 5.0        # [s] standing this long after a persistent fault ends the run
_SOURCES = ('nav200_driver', 'plc_bridge', 'configuration_controller')


class DrillRecorder:
    """Keeps what the figures need of the messages an `Observer` hands it (`Observer.listen`).

    Times are the observer's: s after the goal, those before it negative.
    """

    def __init__(self, hardware_ids: set[str]) -> None:
        self.record = Record()
        self.hardware_ids = hardware_ids
        self.last_moving = 0.0             # when |v| was last >= STAND_SPEED

    def shift(self, dt: float) -> None:
        """The goal went out: the times kept move by -dt, to count from it."""
        r = self.record
        r.odom = [replace(s, t=s.t - dt) for s in r.odom]
        r.alarms = [replace(a, t=a.t - dt) for a in r.alarms]
        r.poses = [t - dt for t in r.poses]
        r.modes = [(t - dt, m) for t, m in r.modes]
        self.last_moving -= dt

    def on_odom(self, t: float, msg: Odometry) -> None:
        """A sample of the truth."""
        p, q, v = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist
        stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        sample = Sample(t, stamp, p.x, p.y, quaternion_to_yaw(q.x, q.y, q.z, q.w),
                        v.linear.x, v.linear.y, v.angular.z)
        self.record.odom.append(sample)
        if sample.speed >= STAND_SPEED:
            self.last_moving = sample.t

    def on_diagnostics(self, t: float, msg: DiagnosticArray) -> None:
        """An alarm of the graph's own driver, bridge or controller (by hardware id)."""
        for status in msg.status:
            source = status.name.split(':', 1)[0]
            if (source in _SOURCES and status.hardware_id in self.hardware_ids
                    and ord(status.level) >= ERROR):
                self.record.alarms.append(Alarm(t, source, status.message))

    def on_status(self, t: float, msg: DiagnosticStatus, values: dict[str, str]) -> None:
        """The controller's mode, and its alarm."""
        self.record.modes.append((t, values.get('mode', '')))
        if ord(msg.level) >= ERROR:
            self.record.alarms.append(Alarm(t, 'controller_status', msg.message))

    def on_pose(self, t: float, _msg: PoseStamped) -> None:
        """When a pose arrived (the rate the driver delivers)."""
        self.record.poses.append(t)


class Injector:
    """Makes and undoes the faults of a drill on time; `injections` says what it did."""

    def __init__(self, node: Node, graph: Any, args: argparse.Namespace, drill: Drill) -> None:
        ns = args.namespace.rstrip('/')
        self.graph = graph
        self.injections = [Injection(f) for f in drill.faults]
        self.down: set[str] = set()           # killed, not restarted yet
        self.paused: set[str] = set()
        self.restarted: list[tuple[float, str]] = []
        self._namespace = ns or '/'
        self._range = args.discovery_range
        self._children: dict[int, list[subprocess.Popen]] = {}   # fault -> its processes
        self._pending: list[tuple[Injection, Any]] = []
        self._events = sorted(
            [(f.at, k, True) for k, f in enumerate(drill.faults) if not f.standing]
            + [(f.end, k, False) for k, f in enumerate(drill.faults) if f.end is not None],
            key=_event_order)
        self._standing = [k for k, f in enumerate(drill.faults) if f.standing]
        self._rate = NAV200_DRIVER.resolve(args.params_file, ns)['rate']
        kinds = {f.kind for f in drill.faults}
        self._clients: dict[str, Any] = {}
        for kind, srv, name in (
                ('nav200_unplug', SetBool, 'plant_simulator/nav200_connected'),
                ('plc_unplug', SetBool, 'plant_simulator/plc_connected'),
                ('sim', SetParametersAtomically, 'plant_simulator/set_parameters_atomically'),
                ('pose_rate', SetParameters, 'nav200_driver/set_parameters')):
            wanted = (kinds & {'pose_freeze', 'pose_offset', 'pose_rate'} if kind == 'sim'
                      else kind in kinds)
            if wanted:
                self._clients[kind] = node.create_client(srv, f'{ns}/{name}')

    def ready(self) -> bool:
        """Every service the drill needs is there."""
        return all(c.service_is_ready() for c in self._clients.values())

    @property
    def last_onset(self) -> float:
        """When the latest fault so far was made (s after the goal)."""
        return max((i.onset for i in self.injections if i.onset is not None), default=0.0)

    def settled(self) -> bool:
        """Every fault made, and every transient one undone, by now."""
        return not self._events and not self._standing and all(
            i.onset is not None and (i.fault.persistent or i.cleared is not None)
            for i in self.injections)

    def step(self, t: float, mode: str) -> None:
        """Make or undo what is due at `t`, the controller's status saying `mode`."""
        if mode in STANDS:
            for k in self._standing:
                span = self.injections[k].fault.span
                self._events.append((t, k, True))
                if span is not None:
                    self._events.append((t + span, k, False))
            self._standing.clear()
            self._events.sort(key=_event_order)
        while self._events and self._events[0][0] <= t:
            _, k, start = self._events.pop(0)
            injection = self.injections[k]
            if start:
                injection.onset = t
            else:
                injection.cleared = t
            self._act(injection, start, t)

    def _act(self, injection: Injection, start: bool, t: float) -> None:
        f = injection.fault
        if f.kind in ('nav200_unplug', 'plc_unplug'):
            self._call(injection, f.kind, SetBool.Request(data=not start))
        elif f.kind == 'pose_freeze':
            self._set_sim(injection, {'drill.pose_freeze': start})
        elif f.kind == 'pose_offset':
            dx, dy, dtheta = (f.dx, f.dy, f.dtheta) if start else (0.0, 0.0, 0.0)
            self._set_sim(injection, {'drill.pose_offset_x': dx, 'drill.pose_offset_y': dy,
                                      'drill.pose_offset_theta': dtheta,
                                      'drill.pose_offset_ramp': f.ramp if start else 0.0})
        elif f.kind == 'pose_rate':   # the driver polls at hz and the scan head keeps up
            rate = Parameter('rate', value=f.hz if start else self._rate)
            self._call(injection, 'pose_rate',
                       SetParameters.Request(parameters=[rate.to_parameter_msg()]))
            self._set_sim(injection, {'drill.pose_rate': f.hz if start else 0.0})
        elif f.kind == 'kill':
            if start:
                self.graph.process(f.node).send_signal(signal.SIGKILL)
                self.down.add(f.node)
            else:
                self._restart(f.node, t)
        elif f.kind == 'pause':
            self.graph.process(f.node).send_signal(signal.SIGSTOP if start else signal.SIGCONT)
            (self.paused.add if start else self.paused.discard)(f.node)
        elif f.kind in ('join', 'cpu_load'):
            k = self.injections.index(injection)
            if start:
                self._children[k] = self._start_load(f)
            else:
                self._stopped(injection, self._children.pop(k, []))

    def _restart(self, name: str, t: float) -> None:
        self.graph.restart(name)
        self.down.discard(name)
        self.restarted.append((t, name))

    def _set_sim(self, injection: Injection, values: dict[str, object]) -> None:
        request = SetParametersAtomically.Request(
            parameters=[Parameter(k, value=v).to_parameter_msg() for k, v in values.items()])
        self._call(injection, 'sim', request)

    def _call(self, injection: Injection, client: str, request: Any) -> None:
        future = self._clients[client].call_async(request)
        self._pending.append((injection, future))
        future.add_done_callback(lambda f: self._answered(injection, f.result()))

    @staticmethod
    def _answered(injection: Injection, response: Any) -> None:
        if isinstance(response, SetBool.Response):
            refusals = [] if response.success else [response.message]
        else:   # SetParameters: results; SetParametersAtomically: one result
            results = getattr(response, 'results', None) or [response.result]
            refusals = [r.reason for r in results if not r.successful]
        if refusals:
            injection.ok = False
            injection.note = f'refused: {"; ".join(refusals)}'

    def unanswered(self) -> None:
        """Mark the injections whose service never answered (the node was not there)."""
        for injection, future in self._pending:
            if not future.done():
                injection.ok = False
                injection.note = (injection.note + ' no answer from the service').strip()

    def _start_load(self, f: Any) -> list[subprocess.Popen]:
        """The processes of a join (the joiner) or a CPU load (busy loops)."""
        if f.kind == 'cpu_load':
            return graph_joiner.busy_loops(f.processes)
        return [graph_joiner.start(self._namespace, f.period, self._range)]

    @staticmethod
    def _stopped(injection: Injection, children: list[subprocess.Popen]) -> None:
        died = _stop(children)
        if died:
            injection.ok = False
            injection.note = (f'{injection.note} {len(died)} of its processes ended before '
                              f'the fault did (exit {died[0]})').strip()

    def release(self) -> None:
        """Let paused processes run again (so that they can be stopped); end every load."""
        for k, children in self._children.items():
            self._stopped(self.injections[k], children)
        self._children.clear()
        for name in list(self.paused):
            self.graph.process(name).send_signal(signal.SIGCONT)
        self.paused.clear()


def _event_order(event: tuple[float, int, bool]) -> tuple[float, bool]:
    """By time, an undo before a new onset at the same time."""
    return event[0], not event[2]


def _stop(children: list[subprocess.Popen]) -> list[int]:
    """SIGTERM, then SIGKILL after 5 s: a load never outlives its fault.

    Returns the exit codes of those that had ended on their own before: they did not load.
    """
    died = [c.returncode for c in children if c.poll() is not None]
    for child in children:
        child.terminate()
    for child in children:
        try:
            child.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            child.kill()
            child.wait()
    return died


def _wait(node: Node, condition: Callable[[], bool], stop: threading.Event,
          timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while not condition():
        if stop.is_set() or time.monotonic() > deadline:
            return False
        rclpy.spin_once(node, timeout_sec=0.05)
    return True


def run_drill(node: Node, graph: Any, observer: Observer, args: argparse.Namespace, drill: Drill,
              stop: threading.Event, ready: Callable[[], bool]) -> int:
    """Drive to the goal through the drill; print (and write) the figures.

    The exit code: 0 if the run ended as expected (the goal reached, or with a persistent
    fault, standing and never reached), 1 otherwise, 130 on Ctrl-C.
    """
    ns = args.namespace.rstrip('/')
    recorder = DrillRecorder({*graph.links, f'{ns}/configuration_controller'})
    observer.listen(recorder)
    injector = Injector(node, graph, args, drill)
    if not _wait(node, lambda: ready() and injector.ready(), stop, 30.0):
        if stop.is_set():
            return 130
        print(f'bringup: the graph did not come up for the drill (exited: {graph.dead()}); '
              f'logs in {args.log_dir}', file=sys.stderr)
        return 1
    x, y, theta = args.goal
    goal = goal_message(x, y, theta, 'map', node)
    observer.start()
    observer.goal_pub.publish(goal)
    print(f'bringup: goal ({x}, {y}, {theta}) sent; drill of {len(drill.faults)} faults',
          flush=True)
    try:
        outcome, resend = _loop(node, graph, observer, args, drill, stop, recorder, injector,
                                goal)
    finally:
        injector.release()
    injector.unanswered()
    record = recorder.record
    record.end = observer.now()
    figs = figures(drill, injector.injections, record, args.goal, observer.true_pose, outcome)
    figs.update(drill=str(args.drill), start=list(args.start), goal_resent=resend)
    print('bringup: drill figures (times after the onset; truth from sim/true_odom)')
    print(table(figs), flush=True)
    if args.drill_report is not None:
        args.drill_report.parent.mkdir(parents=True, exist_ok=True)
        args.drill_report.write_text(json.dumps(_finite(figs), indent=2, allow_nan=False)
                                     + '\n')
        print(f'bringup: drill report written to {args.drill_report}')
    if outcome == 'interrupted':
        return 130
    return 0 if figs['as_expected'] else 1


def _finite(value: Any) -> Any:
    """JSON has no NaN or inf: null instead."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    return value


def _loop(node: Node, graph: Any, observer: Observer, args: argparse.Namespace, drill: Drill,
          stop: threading.Event, recorder: DrillRecorder, injector: Injector,
          goal: PoseStamped) -> tuple[str, int]:
    """Spin until the run is decided; (outcome, times the goal was sent again)."""
    resend_after: float | None = None
    resent = 0
    while True:
        rclpy.spin_once(node, timeout_sec=0.01)
        t = observer.now()
        if stop.is_set():
            return 'interrupted', resent
        injector.step(t, observer.mode)
        for when, name in injector.restarted:
            if name == 'configuration_controller':
                resend_after = when
        injector.restarted.clear()
        if (resend_after is not None and observer.status_t > resend_after
                and observer.goals_accepted == 0):
            # The restarted controller is up (it speaks) but has no goal: send it again,
            # then once a second until it is taken.
            observer.goal_pub.publish(goal)
            resent += 1
            resend_after = t + 1.0
        elif resend_after is not None and observer.goals_accepted > 0 and (
                observer.status_t > resend_after):
            resend_after = None
        dead = set(graph.dead()) - injector.down
        if dead:
            print(f'bringup: {sorted(dead)} exited during the drill; logs in {args.log_dir}',
                  file=sys.stderr)
            return 'failed', resent
        if t > args.timeout:
            return 'timeout', resent
        if not injector.settled():
            continue
        if observer.mode == 'reached':
            return 'reached', resent
        if (drill.persistent and t - injector.last_onset >= STAND_HOLD
                and t - recorder.last_moving >= STAND_HOLD):
            return 'stopped', resent
