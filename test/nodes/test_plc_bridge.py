"""The real `plc_bridge` process against the emulated PLC over a pty, through rclpy and DDS.

Each `Rig` is one PLC emulator (in this process), one bridge started through its console
script under its own namespace, and one rclpy node that publishes `drive_command` and listens
to `drive_feedback` and `/diagnostics`. That node is named `configuration_controller` in the
bridge's namespace: the bridge takes drive_command from its `commander` only. Waits are
conditions with deadlines: a check that something does not happen waits for N more command
frames at the PLC (and N more drive_commands) and then looks at them. The emulator's clock
(time.monotonic, shared with this process) gives the measured times; its cycle count paces
the test's publishers.
"""
from __future__ import annotations

from collections.abc import Callable, Iterator
import itertools
import math
import signal
import statistics
import threading
import time

from process_harness import Processes, ros_args
import pytest
from ros_harness import namespace, RosTestNode, Status
from sensor_msgs.msg import JointState

from forklift_nav.core.health import ERROR, OK, STALE, WARN
from forklift_nav.params.params_file import node_params
from forklift_nav.plc.emulator import PlcEmulator, PlcState
from forklift_nav.plc.parameters import PLC_BRIDGE
from forklift_nav.plc.protocol import COMMAND_PERIOD, CommandFrame, WATCHDOG_TIMEOUT
from forklift_nav.ros.publisher_check import (
    commander_verdict,
    CommanderCheck,
    UNKNOWN_NAME,
)

DEFAULTS = PLC_BRIDGE.defaults()
R = DEFAULTS['truck.wheel_radius']
COMMANDER = DEFAULTS['commander']       # the fake controller's name
CONTROLLER_PERIOD = 0.1                 # [s] the controller publishes drive_command at 10 Hz
Frame = tuple[float, CommandFrame]      # as the PLC received it: (monotonic time, frame)


def joint_command(v: float, delta: float, names: tuple[str, str] = (
        'steering_joint', 'traction_joint')) -> JointState:
    """The documented drive_command: steering position, traction velocity in rad/s."""
    return JointState(name=list(names), position=[delta, math.nan],
                      velocity=[math.nan, v / R])


class Rig(RosTestNode):
    """Emulated PLC + bridge process + test node; `close()` releases all of them.

    While `command` is set, spinning republishes it at 10 Hz, as the controller would; the
    PLC's cycle count paces it, and that runs on whatever the bridge does.
    """

    def __init__(self, processes: Processes, tag: str, port_present: bool = True) -> None:
        super().__init__(COMMANDER, namespace(f'plc_{tag}'), diagnostics=True)
        self.frames: list[Frame] = []
        self._frames_lock = threading.Lock()
        self.plc = PlcEmulator(link_path=str(processes.directory / f'plc_{tag}'),
                               on_command=self._record).start()
        self.port = self.plc.path
        if not port_present:
            self.plc.unplug()
        self.namespace = namespace(f'plc_{tag}')
        self.bridge = processes.start('plc_bridge', *ros_args(
            self.namespace, {'port': self.port, 'diagnostic_updater.period': 0.2}))
        self.pub = self.node.create_publisher(JointState, f'{self.namespace}/drive_command', 10)
        self.feedback: list[JointState] = []
        self.node.create_subscription(JointState, f'{self.namespace}/drive_feedback',
                                      self.feedback.append, 10)
        self.command: JointState | None = None
        self.last_publish = 0.0                                 # [s] monotonic, to measure
        self.published = 0                                      # drive_commands sent
        self._published_at: int | None = None                   # the PLC's cycle count then
        self.on_spin.append(self._republish)
        try:
            self.spin_until(lambda: self.pub.get_subscription_count() > 0
                            and (self.frames or not port_present), 'the bridge to start')
        except AssertionError:
            self.close()
            raise

    def _record(self, command: CommandFrame, t: float) -> None:
        with self._frames_lock:
            self.frames.append((t, command))

    def frames_since(self, t0: float) -> list[Frame]:
        with self._frames_lock:
            return [(t, c) for t, c in self.frames if t >= t0]

    def mark(self) -> int:
        """How many command frames the PLC has received: a mark for `frames_after`."""
        with self._frames_lock:
            return len(self.frames)

    def frames_after(self, mark: int) -> list[Frame]:
        with self._frames_lock:
            return self.frames[mark:]

    def more_frames(self, count: int) -> list[Frame]:
        """Spin until the PLC has received `count` more command frames; those frames."""
        mark = self.mark()
        self.spin_until(lambda: self.mark() >= mark + count, f'{count} more command frames')
        return self.frames_after(mark)

    def every(self, period: float) -> Callable[[], bool]:
        """A pacer: True at its first call and then once per `period` of the PLC's cycles."""
        cycles = round(period / self.plc.cycle)
        last: int | None = None

        def due() -> bool:
            nonlocal last
            count = self.plc.counters()['cycles']
            if last is not None and count - last < cycles:
                return False
            last = count
            return True
        return due

    def log_lines(self, text: str) -> int:
        """How many lines of the bridge's log contain `text`."""
        return sum(text in line for line in self.bridge.output().splitlines())

    def status(self, task: str) -> Status | None:
        return self.diagnostics.get(self.port, task)

    def value(self, task: str, key: str) -> str | None:
        return self.diagnostics.value(self.port, task, key)

    def level(self, task: str) -> int | None:
        return self.diagnostics.level(self.port, task)

    def counter(self, task: str, key: str) -> int:
        return self.diagnostics.counter(self.port, task, key)

    def publish(self, msg: JointState) -> None:
        self._published_at = self.plc.counters()['cycles']
        self.last_publish = time.monotonic()                    # before: a lower bound
        self.pub.publish(msg)
        self.published += 1

    def _republish(self) -> None:
        if self.command is None:
            return
        every = round(CONTROLLER_PERIOD / self.plc.cycle)
        if self._published_at is None \
                or self.plc.counters()['cycles'] - self._published_at >= every:
            self.publish(self.command)

    def drive(self, v: float = 0.5, delta: float = 0.2) -> None:
        """Command (v, delta) at 10 Hz and wait until the emulated wheel follows."""
        self.command = joint_command(v, delta)
        a = self.plc.actuators
        self.spin_until(lambda: self.plc.state is PlcState.ENABLED and abs(a.v - v) < 0.05
                        and abs(a.delta - delta) < 0.01, f'the wheel at {v} m/s, {delta} rad')

    def close(self) -> None:
        self.bridge.stop()
        super().close()
        self.plc.stop()


def still_asking(rig: Rig, count: int) -> list[Frame]:
    """Spin for `count` more command frames at the PLC and half as many drive_commands.

    The controller's 10 Hz against the bridge's 20 Hz: it kept asking all along. The frames
    that came meanwhile.
    """
    mark, published = rig.mark(), rig.published
    rig.spin_until(lambda: rig.mark() >= mark + count and rig.published >= published + count // 2,
                   f'{count} command frames at the PLC and drive_commands meanwhile')
    return rig.frames_after(mark)


@pytest.fixture
def make_rig(processes: Processes) -> Iterator[Callable[..., Rig]]:
    rigs: list[Rig] = []

    def make(tag: str, port_present: bool = True) -> Rig:
        rigs.append(Rig(processes, tag, port_present))
        return rigs[-1]
    yield make
    for rig in rigs:
        rig.close()


@pytest.fixture(scope='module')
def rig(tmp_path_factory) -> Iterator[Rig]:
    shared = Rig(Processes(tmp_path_factory.mktemp('plc_bridge')), 'shared')
    yield shared
    shared.close()

def test_declared_defaults_equal_the_params_file() -> None:
    shipped = node_params('plc_bridge')
    assert {k: shipped[k] for k in DEFAULTS} == DEFAULTS


# -- the one-commander rule, without DDS ----------------------------------------------------

TOPIC, BOSS = '/truck1/drive_command', '/truck1/configuration_controller'
CONTROLLER = ('configuration_controller', '/truck1', (1, 15, 0xA5))
LAPTOP = ('demo_controller', '/', (1, 16, 0xFF))


@pytest.mark.parametrize(('publishers', 'message', 'accept', 'pending', 'named'), [
    ([CONTROLLER], True, True, False, ''),
    ([], False, True, False, ''),                       # nobody commands: nothing to stop
    ([], True, False, True, ''),                        # data before discovery
    ([(UNKNOWN_NAME, '_NODE_NAMESPACE_UNKNOWN_', (7,))], True, False, True, 'gid 07'),
    ([LAPTOP], True, False, False, '/demo_controller (gid 01.10.ff)'),
    ([('configuration_controller', '/', (2,))], False, False, False, '/configuration_'
     'controller (gid 02)'),                            # the right name, another namespace
    ([CONTROLLER, LAPTOP], True, False, False, '2 publishers on /truck1/drive_command, where '
     'only /truck1/configuration_controller may command; foreign: /demo_controller (gid '
     '01.10.ff)'),
    ([CONTROLLER, (*CONTROLLER[:2], (9,))], False, False, False, 'all of them with its name: '
     '/truck1/configuration_controller (gid 01.0f.a5), /truck1/configuration_controller '
     '(gid 09)'),                                       # a second controller, same name
    ([CONTROLLER, (UNKNOWN_NAME, '_NODE_NAMESPACE_UNKNOWN_', (7,))], True, False, False,
     'a node not yet discovered (gid 07)'),             # any second one is a fault
])
def test_the_commander_verdict(publishers: list, message: bool, accept: bool, pending: bool,
                               named: str) -> None:
    verdict = commander_verdict(publishers, BOSS, TOPIC, message)
    assert (verdict.accept, verdict.pending) == (accept, pending)
    assert verdict.blocked is (not accept and not pending)
    assert named in verdict.reason and bool(verdict.reason) is not accept


def test_a_pending_verdict_becomes_a_fault_after_the_grace_unless_messages_stop() -> None:
    now = [0.0]
    graph: list = []
    check = CommanderCheck(lambda: graph, TOPIC, BOSS, grace=0.5, clock=lambda: now[0])
    assert check.check(message=True).pending                    # a message, nobody listed
    now[0] = 0.3
    assert check.check(message=False).pending                   # still arriving (timer)
    now[0] = 0.6
    assert check.check(message=True).blocked                    # a stream from nobody
    now[0] = 1.2
    assert check.check(message=False).accept                    # no more: the commander left
    graph.append(CONTROLLER)
    assert check.check(message=True).accept


# -- through DDS ---------------------------------------------------------------------------

@pytest.mark.dds
def test_commands_arrive_with_the_right_values_and_rate(rig: Rig) -> None:
    rig.drive(0.5, 0.2)
    frames = rig.more_frames(20)
    assert {(c.v, c.delta, c.enable) for _, c in frames} == {(0.5, 0.2, True)}
    assert all((b.seq - a.seq) & 0xFF == 1 for (_, a), (_, b) in itertools.pairwise(frames))
    # 10 Hz drive_command: a frame per new set point and a fixed-rate one between two of them.
    rate = (len(frames) - 1) / (frames[-1][0] - frames[0][0])
    assert 15.0 <= rate <= 30.0, f'{rate:.1f} frames/s'
    # Nothing new (a stale command): the fixed 20 Hz rate alone.
    rig.command = None
    rig.spin_until(lambda: rig.plc.setpoint[0] == 0.0, 'zero speed')
    times = [t for t, _ in rig.more_frames(20)]
    gaps = [b - a for a, b in itertools.pairwise(times)]
    assert statistics.median(gaps) == pytest.approx(COMMAND_PERIOD, abs=0.005)
    assert rig.plc.counters()['watchdog_trips'] == 0
    assert rig.plc.counters()['refused'] == 0


@pytest.mark.dds
def test_feedback_is_republished(rig: Rig) -> None:
    rig.drive(0.5, 0.2)
    sent = rig.plc.counters()['feedback_sent']
    start = len(rig.feedback)
    rig.spin_until(lambda: rig.plc.counters()['feedback_sent'] >= sent + 25,
                   '25 more feedback frames from the PLC')              # 1 s of them
    sent = rig.plc.counters()['feedback_sent'] - sent
    # Every feedback frame is republished (one may have been in flight at the start).
    rig.spin_until(lambda: len(rig.feedback) - start >= sent - 1, 'all feedback republished')
    received = rig.feedback[start:]
    assert received[-1].position[0] == pytest.approx(0.2, abs=0.01)
    msg = received[-1]
    assert list(msg.name) == ['steering_joint', 'traction_joint']
    assert len(msg.position) == len(msg.velocity) == 2 and len(msg.effort) == 0
    assert msg.velocity[1] == pytest.approx(0.5 / R, abs=0.3)       # wheel rad/s
    assert abs(msg.position[1] - rig.plc.actuators.wheel_angle) < 0.5
    angles = [m.position[1] for m in received]
    assert all(b >= a for a, b in itertools.pairwise(angles))
    age = rig.node.get_clock().now().nanoseconds - (msg.header.stamp.sec * 10 ** 9
                                                   + msg.header.stamp.nanosec)
    assert 0 <= age < 2 * 10 ** 9                                   # stamped at arrival


@pytest.mark.dds
def test_stale_drive_command_brings_the_wheel_to_zero(rig: Rig) -> None:
    rig.drive(0.5, 0.2)
    trips = rig.plc.counters()['watchdog_trips']
    rig.command = None
    last = rig.last_publish
    rig.spin_until(lambda: any(c.v == 0.0 for _, c in rig.frames_since(last)), 'a zero frame')
    t_zero, zero = next((t, c) for t, c in rig.frames_since(last) if c.v == 0.0)
    waited = t_zero - last
    timeout = DEFAULTS['command_timeout']
    assert waited >= timeout                                        # not before the timeout
    assert waited <= timeout + COMMAND_PERIOD + 0.25                # the next frame (+ load)
    assert (zero.delta, zero.enable) == (0.2, True)                 # steering kept
    rig.spin_until(lambda: abs(rig.plc.actuators.v) < 1e-3, 'the wheel at standstill')
    rig.spin_until(lambda: rig.value('command', 'stale') == 'true', 'stale in diagnostics')
    assert rig.level('command') == ERROR                          # the commander is silent
    assert rig.plc.counters()['watchdog_trips'] == trips            # the link stayed up
    print(f'stale: zero-speed frame {waited * 1e3:.0f} ms after the last drive_command')


@pytest.mark.dds
def test_invalid_drive_commands_are_refused(rig: Rig) -> None:
    rig.drive(0.3, 0.1)
    start = rig.mark()
    rig.command = None
    nan, inf = math.nan, math.inf
    bad = [
        joint_command(nan, 0.1), joint_command(0.3, nan), joint_command(inf, 0.1),
        joint_command(0.3, 0.1, ('steering_joint', 'wheel')),
        JointState(name=['steering_joint', 'traction_joint'], position=[0.1],
                   velocity=[nan, 2.0]),
        JointState(name=['traction_joint'], position=[nan], velocity=[2.0]),
        joint_command(2.0, 0.1), joint_command(-1.6, 0.1), joint_command(0.3, 1.6),
    ]
    rig.publish(joint_command(0.3, 0.1))
    for msg in bad:
        rig.publish(msg)
    rig.publish(joint_command(0.35, -0.1))
    rig.drive(0.35, -0.1)                                           # the sentinel
    # Every frame carries a good command's steering and at most its speed. The bridge's own
    # brake may lower the speed in between: a set point older than plc.commander.LATE of
    # command_timeout (0.18 s), as a loaded machine can make it, brakes and ramps back.
    speed_of = {0.1: 0.3, -0.1: 0.35}
    frames = {(c.v, c.delta, c.enable) for _, c in rig.frames_after(start)}
    assert all(enable and delta in speed_of and 0.0 <= v <= speed_of[delta]
               for v, delta, enable in frames), frames
    rig.spin_until(lambda: rig.value('command', 'refused_out_of_range') == '3'
                   and rig.value('command', 'refused_not_finite') == '3'
                   and rig.value('command', 'refused_unknown_joint') == '1'
                   and rig.value('command', 'refused_malformed') == '2',
                   'the refusals in /diagnostics')
    assert rig.plc.counters()['refused'] == 0                       # the PLC saw none of them
    assert rig.bridge.running
    for kind in ('malformed', 'unknown_joint', 'not_finite', 'out_of_range'):
        assert rig.log_lines(f'drive_command refused ({kind})') == 1    # logged once per kind


@pytest.mark.dds
def test_feedback_garbage_and_bad_crc_are_survived(rig: Rig) -> None:
    rig.drive()
    rig.plc.inject_garbage()
    rig.plc.inject_bad_crc(3)
    rig.spin_until(lambda: rig.counter('serial link', 'crc_errors') >= 3
                   and rig.counter('serial link', 'garbage_bytes') > 0,
                   'CRC errors and garbage in /diagnostics')
    assert WARN in rig.status('serial link').levels_seen
    count = len(rig.feedback)
    rig.spin_until(lambda: len(rig.feedback) > count + 10, 'feedback after the faults')
    rig.spin_until(lambda: rig.level('serial link') == OK, 'the link OK again')
    assert rig.plc.state is PlcState.ENABLED and rig.bridge.running


@pytest.mark.dds
def test_plc_silence_is_reported_and_survived(rig: Rig) -> None:
    rig.drive()
    rig.plc.set_silent(True)
    rig.spin_until(lambda: rig.level('serial link') == ERROR and rig.level('plc') == STALE,
                   'no feedback in /diagnostics')
    assert 'no feedback' in rig.status('serial link').message
    assert rig.plc.state is PlcState.ENABLED                        # commands kept coming
    rig.plc.set_silent(False)
    rig.spin_until(lambda: rig.level('serial link') == OK and rig.level('plc') == OK,
                   'feedback again')


@pytest.mark.dds
def test_plc_crc_burst_trip_is_reported_and_rearmed(rig: Rig) -> None:
    rig.drive()
    trips = rig.plc.counters()['crc_burst_trips']
    rig.plc.corrupt_received(3)
    rig.spin_until(lambda: rig.plc.counters()['crc_burst_trips'] > trips, 'the PLC to trip')
    rig.spin_until(lambda: rig.counter('plc', 'crc_burst_trips') >= 1
                   and rig.counter('plc', 'plc_crc_errors') >= 3,
                   'the trip in /diagnostics')
    rig.drive()                                                     # re-armed by the bridge


@pytest.mark.dds
def test_emergency_stop_needs_a_zero_speed_command(rig: Rig) -> None:
    rig.drive()
    rig.plc.set_estop(True)
    rig.spin_until(lambda: rig.value('plc', 'estop') == 'true' and rig.level('plc') == ERROR,
                   'the e-stop in /diagnostics')
    rig.spin_until(lambda: abs(rig.plc.actuators.v) < 1e-3, 'the wheel at standstill')
    rig.plc.set_estop(False)
    rig.spin_until(lambda: rig.value('command', 'hold') == 'await zero speed',
                   'the bridge to wait for a zero command')
    held = still_asking(rig, 6)                                     # 0.5 m/s, 0.3 s of frames
    assert not any(c.enable for _, c in held)
    assert rig.plc.state is PlcState.DISABLED
    rig.drive(0.0, 0.2)
    rig.drive(0.5, 0.2)
    assert int(rig.value('plc', 'estop_events')) >= 1


@pytest.mark.dds
def test_port_vanishing_and_returning_resumes(rig: Rig) -> None:
    rig.drive()
    rig.spin_until(lambda: rig.value('serial link', 'opens'), 'diagnostics')
    opens = int(rig.value('serial link', 'opens'))
    rig.plc.unplug()
    rig.spin_until(lambda: rig.value('serial link', 'connected') == 'false',
                   'the port loss in /diagnostics')
    assert rig.level('serial link') == ERROR
    rig.spin_until(lambda: rig.plc.watchdog_tripped, 'the PLC watchdog')
    rig.plc.replug()
    start = rig.mark()
    rig.drive()
    assert rig.frames_after(start)
    rig.spin_until(lambda: int(rig.value('serial link', 'opens')) == opens + 1
                   and rig.level('serial link') == OK
                   and rig.counter('plc', 'watchdog_trips') >= 1, 'the reconnect')
    assert rig.bridge.running


@pytest.mark.dds
def test_missing_port_at_start_is_retried(make_rig: Callable[..., Rig]) -> None:
    rig = make_rig('missing', port_present=False)
    rig.spin_until(lambda: rig.level('serial link') == ERROR
                   and rig.value('serial link', 'connected') == 'false', 'the missing port')
    rig.spin_until(lambda: rig.counter('serial link', 'port_errors') >= 3,
                   'a few re-open attempts')        # the back-off doubles from 0.1 s
    assert rig.bridge.running
    rig.plc.replug()
    rig.drive()
    rig.spin_until(lambda: rig.level('serial link') == OK, 'the link up')
    assert rig.log_lines('PLC port down') == 1                      # logged once


@pytest.mark.dds
def test_killed_bridge_makes_the_plc_brake(make_rig: Callable[..., Rig]) -> None:
    rig = make_rig('kill')
    rig.drive(0.8, 0.0)
    rig.bridge.proc.send_signal(signal.SIGKILL)
    t_kill = time.monotonic()
    rig.bridge.wait(5.0)
    rig.spin_until(lambda: rig.plc.watchdog_tripped, 'the PLC watchdog')
    assert WATCHDOG_TIMEOUT <= rig.plc.trip_time - rig.plc.last_valid_rx \
        <= WATCHDOG_TIMEOUT + rig.plc.cycle + 1e-6
    after_kill = rig.plc.trip_time - t_kill
    assert after_kill <= WATCHDOG_TIMEOUT + rig.plc.cycle + 0.005   # the last frame came before
    rig.spin_until(lambda: abs(rig.plc.actuators.v) < 1e-3, 'the wheel at standstill')
    print(f'SIGKILL: PLC tripped {after_kill * 1e3:.0f} ms after the kill, '
          f'standstill {(time.monotonic() - t_kill) * 1e3:.0f} ms after it (upper bound)')


@pytest.mark.dds
@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_shutdown_sends_a_safe_last_frame(make_rig: Callable[..., Rig],
                                          sig: signal.Signals) -> None:
    rig = make_rig(sig.name)
    rig.drive(0.5, 0.3)
    # Trips before the signal are not the shutdown's (on a loaded 2-core machine a process
    # can stall for 0.2-0.4 s; the ramps keep the rig enabled for longer than they used to).
    trips = rig.plc.counters()['watchdog_trips']
    assert rig.bridge.stop(sig, timeout=10.0) == 0

    _, last = rig.frames[-1]
    assert (last.v, last.enable) == (0.0, False)
    assert rig.plc.state is PlcState.DISABLED                       # stopped, not tripped
    rig.spin_until(lambda: abs(rig.plc.actuators.v) < 1e-3, 'the wheel at standstill')
    assert rig.plc.counters()['watchdog_trips'] == trips


@pytest.mark.dds
def test_a_second_drive_command_publisher_blocks_the_bridge(rig: Rig) -> None:
    rig.drive(0.0, 0.0)                                 # the controller holds the truck still
    start = rig.mark()
    travel0 = rig.plc.actuators.wheel_angle * R
    intruder = RosTestNode('intruder')                  # /intruder, a stray `ros2 topic pub`
    pub = intruder.node.create_publisher(JointState, f'{rig.namespace}/drive_command', 10)
    due = rig.every(0.05)
    intruded = 0

    def publish() -> None:                              # 20 Hz, v = 1 m/s
        nonlocal intruded
        if due():
            pub.publish(joint_command(1.0, 0.0))
            intruded += 1
    rig.on_spin.append(publish)
    try:
        # Blocked at once; the node's name follows its discovery (first "not yet discovered").
        status = rig.spin_until(
            lambda: (s := rig.status('command')) is not None and s.level == ERROR
            and '/intruder (gid ' in s.message and s, 'the block in /diagnostics')
        assert status.message == f'drive_command blocked: {status.values["blocked"]}'
        # Then the controller asks for 0.5 m/s; the intruder keeps publishing, 0.3 s more.
        # The first drive_command after the intruder has gone lifts the block and is used:
        # the controller's zero-speed ones must be long past by then, or one would re-arm.
        rig.command = joint_command(0.5, 0.0)
        frames, published, intruded_then = rig.mark(), rig.published, intruded
        rig.spin_until(lambda: rig.mark() >= frames + 6 and intruded >= intruded_then + 6
                       and rig.published >= published + 3, 'frames while the intruder publishes')
        assert {c.v for _, c in rig.frames_after(start)} == {0.0}
        assert abs(rig.plc.actuators.wheel_angle * R - travel0) <= 0.05   # the idle truck
    finally:
        rig.on_spin.remove(publish)
        intruder.close()
    rig.spin_until(lambda: rig.level('command') == WARN
                   and rig.value('command', 'hold') == 'await zero speed',
                   'the block cleared, waiting for zero speed')
    held = still_asking(rig, 6)                         # 0.5 m/s, 0.3 s of frames
    assert not any(c.enable for _, c in held)           # no restart by itself
    assert rig.plc.state is PlcState.DISABLED
    rig.drive(0.0, 0.0)                                 # a zero command re-arms
    rig.drive(0.5, 0.0)
    assert rig.log_lines('drive_command blocked: ') == 1
    assert rig.log_lines('drive_command block cleared') == 1


@pytest.mark.dds
def test_a_stopped_bridge_resumes_without_a_speed_step(rig: Rig) -> None:
    # The finding: after a SIGSTOP the bridge re-armed with the full-speed set point.
    speeds: list[float] = []
    rig.drive(0.8, 0.0)
    rig.plc.on_step = lambda v, _delta, _h: speeds.append(v)
    try:
        rig.bridge.proc.send_signal(signal.SIGSTOP)
        cycles, published = rig.plc.counters()['cycles'], rig.published
        rig.spin_until(lambda: rig.plc.watchdog_tripped and abs(rig.plc.actuators.v) < 1e-3
                       and rig.published >= published + 5,   # commands keep coming: 0.8 m/s
                       'the PLC stopped while the bridge is')
        stopped = (rig.plc.counters()['cycles'] - cycles) * rig.plc.cycle
        rig.bridge.proc.send_signal(signal.SIGCONT)
        rig.drive(0.8, 0.0)                             # re-armed, ramped up again
    finally:
        rig.bridge.proc.send_signal(signal.SIGCONT)
        rig.plc.on_step = None
    worst = max(abs(b - a) for a, b in itertools.pairwise(speeds)) / rig.plc.cycle
    assert worst <= 1.6                                 # the truck's figure, a_max = 1
    print(f'SIGSTOP {stopped:.2f} s: largest wheel acceleration {worst:.2f} m/s^2')
