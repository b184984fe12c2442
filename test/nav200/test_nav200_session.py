"""`Nav200Session` against the real emulator on a pseudo-terminal, without ROS or DDS.

The emulated truck moves 1 cm in x per position reply, so every fix names the reply it came
from, and the emulator's own log (`sent_positions`, its request lines) is the truth: which
replies were intact, what was asked. The session's time is a `WorkerClock` that only the test
moves, so that its rules (poll slots, reply timeouts, ages, re-open back-off, log throttling)
are checked at exact times and not on this machine's scheduling: `Rig.until` hands out the
next poll slot each time the session has ended one, a dropped reply times out at the session's
next look, and `SessionLink.late` makes an awaited reply late. Where the emulator holds a reply
back, it does so for `HOLD` s of wall time while the test moves the session's clock. Only the
scan head of the emulator turns on the wall clock; its test runs the session on that clock too.
"""
from __future__ import annotations

from collections.abc import Callable, Iterator
import dataclasses
import itertools
import math
import os
import statistics
import threading
import time
from typing import TypeVar

from manual_clock import WorkerClock
import pytest
from waiting import pause, wait_until

from forklift_nav import nav200
from forklift_nav.core.geometry import Pose2D
from forklift_nav.nav200 import Telegram
from forklift_nav.nav200.driver_config import DriverConfig
from forklift_nav.nav200.emulator import Nav200Emulator
from forklift_nav.nav200.fix_checks import fix_variances
from forklift_nav.nav200.session import Fix, LOG_INTERVAL, Nav200Session
from forklift_nav.nav200.session_snapshot import SessionSnapshot
from forklift_nav.ports.serial_link import SerialLink

T = TypeVar('T')
TIMEOUT = 0.2  # the reply timeout in these tests (the driver's default is 0.5 s)
# Fast polls and short setup replies: short tests (the driver's setup timeout is 5 s).
CONFIG = DriverConfig.defaults(rate=40.0, timeout=TIMEOUT, setup_timeout=TIMEOUT)
HEADING = 0.5
# [s] of wall time the emulator holds a reply back: ample for the test and the session to move
# and read the session's clock meanwhile, on a loaded machine.
HOLD = 0.3
LOOK = 0.005  # [s] the longest the link waits for the port without looking for a `late` order
SETUP_REQUESTS = frozenset({'SA', 'PA', 'PN', 'PL'})  # those the emulator's setup_delay holds
# After a fix, five reads take the worker past its end of the slot (`_announce`), its look at
# the next slot and, were that due, the write of the next request.
SETTLE_READS = 5


class SessionLink(SerialLink):
    """The session's `SerialLink` on the pty; notes each request with the session's time.

    `late(seconds)` moves the session's clock on while it waits for a reply: at its next wait,
    after the awaited reply's deadline was set, as if that reply took `seconds` (None: the
    request's timeout, so that it times out).
    """

    def __init__(self, path: str, clock: Callable[[], float],
                 timeout_of: Callable[[str], float]) -> None:
        super().__init__(path, 19200, 'even', backoff_initial=0.05, backoff_max=0.2,
                         clock=clock)
        self.session_clock = clock
        self.sent: list[tuple[float, str]] = []  # (session time, code) of each request written
        self._timeout_of = timeout_of
        self._late: tuple[float | None] | None = None
        self._late_lock = threading.Lock()

    def late(self, seconds: float | None = None) -> None:
        assert isinstance(self.session_clock, WorkerClock), 'the wall clock cannot be moved'
        with self._late_lock:
            self._late = (seconds,)

    def write(self, data: bytes) -> bool:
        now = self.session_clock()
        written = super().write(data)
        if written:
            self.sent.append((now, Telegram.decode(data).code))
        return written

    def wait_readable(self, timeout: float, wake_fd: int | None = None) -> bool:
        for _ in range(max(1, math.ceil(timeout / LOOK))):
            with self._late_lock:
                late, self._late = self._late, None
            if late is not None and isinstance(self.session_clock, WorkerClock):
                seconds = late[0]
                self.session_clock.advance(
                    self._timeout_of(self.sent[-1][1]) if seconds is None else seconds)
                return False   # the session looks at its clock before it looks at the port
            if super().wait_readable(min(timeout, LOOK), wake_fd):
                return True
        return False


class Rig:
    """One emulator, one session on it, and everything the session hands out.

    `clock` is the session's (None: the wall clock). `expire_drops`: a dropped reply times out
    at the session's next look. `slow_setup`: the session's clock moves that far while the
    emulator holds back a setup reply (its `setup_delay`, `HOLD`).
    """

    def __init__(self, path: str, config: DriverConfig, clock: WorkerClock | None, *,
                 expire_drops: bool, slow_setup: float | None) -> None:
        self.path, self.clock = path, clock
        self.expire_drops, self.slow_setup = expire_drops, slow_setup
        self.requests: list[str] = []  # the codes, as the emulator received them
        self.dropped = 0               # replies the emulator dropped
        self.fixes: list[Fix] = []
        self.delivered: list[float] = []  # time.monotonic() at each on_fix
        self.logs: list[tuple[str, str]] = []
        self._at_next_fix: list[Callable[[], None]] = []
        self._slot_ended = (0, 0)
        self.emulator: Nav200Emulator | None = None
        session_clock: Callable[[], float] = time.monotonic if clock is None else clock
        self.link = SessionLink(path, session_clock, self._timeout_of)
        self.session = Nav200Session(self.link, config, self._on_fix, stamp_clock=time.monotonic,
                                     log=lambda level, line: self.logs.append((level, line)),
                                     clock=session_clock)

    def start_emulator(self, **options: object) -> Nav200Emulator:
        counter = itertools.count(1)
        if self.slow_setup is not None:
            options['setup_delay'] = HOLD
        self.emulator = Nav200Emulator(lambda: (0.01 * next(counter), 2.0, HEADING), self.path,
                                       log=self._on_line, **options).start()
        return self.emulator

    def _timeout_of(self, code: str) -> float:
        config = self.session.config
        return config.timeout if code in nav200.POSITION_REQUESTS else config.setup_timeout

    def _on_line(self, line: str) -> None:
        # In the emulator's thread: a request as it came in, a reply as it went out (or not).
        if line.startswith('<- '):
            code = line.split()[1]
            self.requests.append(code)
            if self.slow_setup is not None and code in SETUP_REQUESTS:
                self.link.late(self.slow_setup)
        elif line.endswith(' dropped'):
            self.dropped += 1
            if self.expire_drops:
                self.link.late()

    def _on_fix(self, fix: Fix) -> None:
        self.delivered.append(time.monotonic())   # first: `check_fixes` copies `fixes` first
        self.fixes.append(fix)
        while self._at_next_fix:
            self._at_next_fix.pop(0)()

    def step(self) -> None:
        """What `until` does between two looks: the next poll slot once the last has ended.

        Every slot ends in a poll or a failed request, and the next slot is never more than
        one period ahead of the clock. One period per ended slot keeps any awaited reply far
        from its timeout (a period is shorter than both timeouts).
        """
        if self.clock is not None:
            snapshot = self.session.snapshot()
            ended = (snapshot.polls, snapshot.consecutive_failures)
            if ended != self._slot_ended:
                self._slot_ended = ended
                self.clock.advance(1.0 / self.session.config.rate)
        pause()

    def until(self, condition: Callable[[], T], what: str, timeout: float = 10.0) -> T:
        """`wait_until` with the session's slots handed out (`step`)."""
        return wait_until(condition, what, timeout, step=self.step)

    def reopening(self, condition: Callable[[], object], what: str) -> None:
        """Wait for `condition`, the clock passing the longest re-open back-off at each look.

        Only while the port is closed: no reply is awaited then.
        """
        def step() -> None:
            assert self.clock is not None
            self.clock.advance(self.link.backoff_max)
            pause()

        wait_until(condition, what, step=step)

    def at_next_fix(self, action: Callable[[], None]) -> None:
        """Run `action` in the worker right after the next fix, and wait until it ran."""
        done = threading.Event()
        self._at_next_fix.append(lambda: (action(), done.set()))
        self.until(done.is_set, 'a fix')

    def jump(self, seconds: float) -> None:
        """Move the session's clock forward between two polls."""
        assert self.clock is not None
        clock = self.clock
        self.at_next_fix(lambda: clock.advance(seconds))

    def codes(self, start: int = 0) -> list[str]:
        return self.requests[start:]

    def polled(self) -> list[float]:
        """The session's times of its PP requests."""
        return [t for t, code in self.link.sent if code == 'PP']

    def snapshot(self) -> SessionSnapshot:
        return self.session.snapshot()

    def wait_for_fixes(self, count: int) -> None:
        """Wait until `count` more fixes arrived."""
        target = len(self.fixes) + count
        self.until(lambda: len(self.fixes) >= target, f'{count} more fixes')

    def warnings(self) -> list[str]:
        return [line.split(':')[0] for level, line in self.logs if level == 'warn']

    def recoveries(self) -> list[str]:
        return [line.split(':')[0] for level, line in self.logs if level == 'info']

    def check_fixes(self, lost: int = 0) -> None:
        """Every fix is one intact reply, each at most once and in order, stamped on arrival.

        At most `lost` intact replies sent before the last fix are missing.
        """
        # The fixes first: a reply sent after them cannot be one of them, while a fix taken
        # after the replies could come from a reply sent in between (the worker runs on).
        fixes, delivered = list(self.fixes), list(self.delivered)
        emulator = self.emulator
        assert emulator is not None
        last = round(fixes[-1].pose.x * 1000.0)   # the emulator notes a reply after sending it
        wait_until(lambda: any(round(e.truck.x * 1000.0) == last
                               for e in list(emulator.sent_positions)),
                   'the reply of the last fix noted')
        sent = list(emulator.sent_positions)
        index = {round(entry.truck.x * 1000.0): i for i, entry in enumerate(sent)}
        published = [index.get(round(fix.pose.x * 1000.0)) for fix in fixes]
        assert None not in published, 'a fix that matches no reply'
        assert published == sorted(set(published)), 'a reply published twice or out of order'
        assert all(sent[i].intact for i in published), [sent[i] for i in published]
        good = [i for i, entry in enumerate(sent[:published[-1] + 1]) if entry.intact]
        assert set(published) <= set(good) and len(good) - len(published) <= lost, \
            f'intact replies not published: {sorted(set(good) - set(published))}'
        for fix in fixes:
            assert fix.position.quality >= self.session.config.min_quality
            assert (fix.pose.y, fix.pose.theta) == pytest.approx((2.0, HEADING), abs=1e-3)
        # On arrival: after the emulator measured the fix, before the session handed it out.
        assert sent[published[-1]].sampled <= fixes[-1].stamp <= delivered[len(fixes) - 1]

    def close(self) -> None:
        self.session.stop()
        if self.emulator is not None:
            self.emulator.stop()


@pytest.fixture
def make(tmp_path) -> Iterator[Callable[..., Rig]]:
    """`make(config, wall_clock=, expire_drops=, slow_setup=, port_missing=, **emulator_options)`.

    An emulator and a session, started; on a `WorkerClock` unless `wall_clock`.
    `port_missing=True` starts no emulator. At teardown all are stopped, and their threads and
    ptys gone.
    """
    made: list[Rig] = []

    def factory(config: DriverConfig = CONFIG, *, wall_clock: bool = False,
                expire_drops: bool = True, slow_setup: float | None = None,
                port_missing: bool = False, **emulator_options: object) -> Rig:
        rig = Rig(str(tmp_path / f'nav200_{len(made)}'), config,
                  None if wall_clock else WorkerClock('nav200-session'), expire_drops=expire_drops,
                  slow_setup=slow_setup)
        made.append(rig)
        if not port_missing:
            rig.start_emulator(**emulator_options)
        rig.session.start()
        return rig

    yield factory
    for rig in made:
        rig.close()
        assert not rig.link.is_open and not os.path.lexists(rig.path)
    names = {thread.name for thread in threading.enumerate()}
    assert not names & {'nav200-session', 'nav200-emulator'}, names


# ---------------------------------------------------------------------------------------------
# Setting up and polling

@pytest.mark.parametrize(('sliding_mean', 'positioning'), [(0, 'PA'), (4, 'PN')])
def test_setup_goes_standby_version_positioning_layer_then_polls(make, sliding_mean: int,
                                                                 positioning: str) -> None:
    rig = make(dataclasses.replace(CONFIG, layer=1, sliding_mean=sliding_mean),
               layers=(0, 1))
    rig.wait_for_fixes(5)
    assert rig.codes()[:7] == ['SA', 'SV', 'ST', positioning, 'PL', 'PP', 'PP']
    assert (rig.emulator.mode, rig.emulator.layer) == ('P', 1)
    assert rig.emulator.sliding_mean == sliding_mean
    snapshot = rig.snapshot()
    assert (snapshot.state, snapshot.version) == ('positioning', '1.3.2 NAV200 emulator')
    assert (snapshot.connected, snapshot.opens, snapshot.consecutive_failures) == (True, 1, 0)
    assert snapshot.fixes >= 5 and snapshot.polls >= snapshot.fixes
    rig.check_fixes()
    assert rig.logs == []


def test_polls_at_the_configured_rate_and_a_late_slot_restarts_the_schedule(make) -> None:
    period = 0.05
    rig = make(dataclasses.replace(CONFIG, rate=1.0 / period, timeout=0.5))
    clock = rig.clock
    wait_until(lambda: rig.fixes, 'the first fix')   # the first slot is due at once
    start = rig.polled()[0]

    def poll_at(moment: float) -> None:
        """Move the clock to 10 ms before `moment`: no poll; then 10 ms past it: one poll.

        Called right after a request went out: the clock moves while its reply is awaited,
        well within the timeout.
        """
        count = len(rig.polled())
        clock.advance(moment - 0.01 - clock.now)
        wait_until(lambda: len(rig.fixes) >= count, 'the fix of the last poll')
        clock.wait_reads(SETTLE_READS)
        assert len(rig.polled()) == count, f'a poll before the slot at {moment}'
        clock.advance(0.02)
        wait_until(lambda: len(rig.polled()) > count, f'the poll of the slot at {moment}')

    # Each slot is polled once, not before its time, and a poll 10 ms into its slot does not
    # move the next one: the polls are one period apart.
    for slot in range(1, 7):
        poll_at(start + slot * period)
    wait_until(lambda: len(rig.fixes) == 7, 'the last fix')
    assert rig.polled()[1:] == pytest.approx([start + k * period + 0.01 for k in range(1, 7)])
    assert rig.snapshot().rate == pytest.approx(1.0 / period, rel=0.1)
    # A reply 0.15 s late (within the timeout) costs three slots: the next poll comes at once,
    # and no burst of polls makes up for the others. The schedule starts again from it.
    rig.link.late(0.15)
    poll_at(start + 7 * period)
    late = start + 7 * period + 0.01 + 0.15
    wait_until(lambda: len(rig.polled()) == 9, 'the poll after the late reply')
    wait_until(lambda: len(rig.fixes) == 9, 'its fix')
    clock.wait_reads(SETTLE_READS)
    assert rig.polled()[7:] == pytest.approx([start + 7 * period + 0.01, late])
    poll_at(late + period)
    assert rig.polled()[9:] == pytest.approx([late + period + 0.01])
    assert rig.emulator.requests['SA'] == 1  # late but in time: no failure
    assert rig.snapshot().timeouts == 0


# ---------------------------------------------------------------------------------------------
# Faults: counted, logged once, never published

# case: emulator fault, count, other inject() arguments, snapshot counter, logged fault kind,
# whether the request failed (and is retried: fewer than failures_before_reinit in a row).
# The 'slow' reply is held back for HOLD s, and is later than the timeout on the session's clock.
FAULTS = {
    'no_fix': ('quality', 3, {'quality': -1}, 'invalid_fixes', 'no_fix', False),
    'no_fix_2': ('quality', 2, {'quality': -2}, 'invalid_fixes', 'no_fix', False),
    'low_quality': ('quality', 3, {'quality': 49}, 'low_quality_fixes', 'low_quality', False),
    'bad_bcc': ('bad_bcc', 2, {}, 'bcc_errors', 'bcc', True),
    'error': ('error', 2, {}, 'device_errors', 'device_error', True),
    'drop': ('drop', 2, {}, 'timeouts', 'timeout', True),
    'slow': ('slow', 1, {'delay': HOLD}, 'timeouts', 'timeout', True),
}


@pytest.mark.parametrize('case', list(FAULTS))
def test_a_bad_reply_is_counted_logged_once_and_never_published(make, case: str) -> None:
    fault, count, options, counter, kind, failed = FAULTS[case]
    rig = make()
    rig.wait_for_fixes(3)
    before = getattr(rig.snapshot(), counter)
    retries = rig.snapshot().retries
    first = len(rig.emulator.sent_positions)
    rig.emulator.inject(fault, count, **options)
    rig.until(lambda: rig.emulator.pending_faults == 0, f'the {case} faults')
    if fault == 'slow':
        rig.link.late()   # while the emulator holds it back: it comes after the timeout
    rig.wait_for_fixes(3)
    snapshot = rig.snapshot()
    assert getattr(snapshot, counter) == before + count
    assert snapshot.consecutive_failures == 0 and snapshot.state == 'positioning'
    sent = list(rig.emulator.sent_positions)
    faulted = [i for i in range(first, len(sent)) if sent[i].fault]
    assert len(faulted) == count and not any(sent[i].intact for i in faulted)
    rig.check_fixes()
    assert (rig.warnings(), rig.recoveries()) == ([kind], [kind])
    # A failed request is retried, fewer than failures_before_reinit failures in a row never
    # re-run the setup; after a timeout a PL echo first makes sure that no late reply is
    # still to come. A reply that only carries a bad fix is no failure at all. The k-th PP
    # is answered by the k-th entry of sent_positions.
    polls = [i for i, code in enumerate(rig.codes()) if code == 'PP']
    after_fault = rig.codes()[polls[faulted[0]] + 1:polls[faulted[0]] + 3]
    assert after_fault == (['PL', 'PP'] if kind == 'timeout' else ['PP', 'PP'])
    assert rig.emulator.requests['SA'] == 1
    assert (snapshot.retries - retries, snapshot.reinits) == (count if failed else 0, 0)
    if case == 'error':
        assert 'no reflectors in layer' in snapshot.last_device_error


@pytest.mark.parametrize('fault', ['garbage', 'split'])
def test_intact_replies_in_line_noise_or_pieces_are_published(make, fault: str) -> None:
    rig = make()
    rig.wait_for_fixes(3)
    first = len(rig.emulator.sent_positions)
    rig.emulator.inject(fault, count=5)
    rig.until(lambda: rig.emulator.pending_faults == 0, f'the {fault} replies')
    rig.wait_for_fixes(3)
    faulted = [e for e in list(rig.emulator.sent_positions)[first:] if e.fault]
    assert [e.fault for e in faulted] == [fault] * 5 and all(e.intact for e in faulted)
    if fault == 'split':
        rig.check_fixes()
        assert rig.snapshot().discarded_bytes == 0
        assert rig.emulator.requests['SA'] == 1 and rig.warnings() == []
    else:
        # Noise that ends like the awaited reply's header makes a complete frame with a bad
        # BCC out of it and the reply's first bytes: the request fails at once (that rule is
        # docs/nav200_driver.md "bad BCC"), the reply is lost and counted as a BCC error.
        failed = rig.snapshot().bcc_errors
        rig.check_fixes(lost=failed)
        assert rig.snapshot().bcc_errors >= failed and rig.warnings() in ([], ['bcc'])
        assert rig.snapshot().discarded_bytes >= rig.emulator.garbage_bytes


def test_failures_in_a_row_are_counted_until_a_good_reply(make) -> None:
    rig = make(expire_drops=False)
    rig.wait_for_fixes(3)
    # A poll and the PL after its timeout, then four standby requests of the new set-up go
    # unanswered; each times out when the test says so.
    rig.emulator.inject('drop', count=6, any_reply=True)
    for dropped in range(1, 7):
        rig.until(lambda count=dropped: rig.dropped == count, f'dropped reply {dropped}')
        if dropped == 4:
            snapshot = rig.snapshot()
            assert (snapshot.consecutive_failures, snapshot.state) == (3, 'initialising')
        rig.link.late()
    rig.wait_for_fixes(2)
    snapshot = rig.snapshot()
    assert (snapshot.consecutive_failures, snapshot.timeouts) == (0, 6)
    assert rig.codes().count('SA') == 1 + 5
    # Re-initialised after the failed PL and after each failed set-up; no poll was retried.
    assert (snapshot.retries, snapshot.reinits) == (0, 5)
    assert (rig.warnings(), rig.recoveries()) == (['timeout'], ['timeout'])


def test_episodes_within_the_log_interval_are_counted_but_not_logged_again(make) -> None:
    rig = make()
    rig.wait_for_fixes(3)
    for episode in range(3):
        if episode == 2:
            rig.jump(LOG_INTERVAL)
        rig.emulator.inject('drop')
        rig.until(lambda: rig.emulator.pending_faults == 0, 'the dropped reply')
        rig.wait_for_fixes(2)
        assert rig.snapshot().timeouts == episode + 1
    assert (rig.warnings(), rig.recoveries()) == (['timeout'] * 2, ['timeout'] * 2)
    assert rig.logs[0] == ('warn', f'timeout: no reply to PP within {TIMEOUT:g} s (further '
                                   'ones are counted in /diagnostics)')
    assert rig.logs[1] == ('info', 'timeout: recovered')


# ---------------------------------------------------------------------------------------------
# The port

def test_the_port_vanishes_and_comes_back(make) -> None:
    rig = make()
    rig.wait_for_fixes(3)
    rig.emulator.unplug()
    rig.until(lambda: not rig.snapshot().connected, 'the link to close')
    rig.reopening(lambda: rig.snapshot().port_errors >= 3, 'failed re-opens')
    snapshot, count = rig.snapshot(), len(rig.fixes)
    assert snapshot.state == 'disconnected' and 'cannot open' in snapshot.last_error
    rig.reopening(lambda: rig.snapshot().port_errors >= snapshot.port_errors + 2,
                  'two more failed re-opens')
    assert len(rig.fixes) == count, 'a fix without a port'
    first = len(rig.requests)
    rig.emulator.replug()
    rig.clock.advance(rig.link.backoff_max)   # the next attempt is due
    rig.wait_for_fixes(3)
    snapshot = rig.snapshot()
    assert (snapshot.connected, snapshot.opens, snapshot.state) == (True, 2, 'positioning')
    # A new opening may be a new device: the version is asked again.
    assert rig.codes(first)[:6] == ['SA', 'SV', 'ST', 'PA', 'PL', 'PP']
    assert (rig.warnings(), rig.recoveries()) == (['port'], ['port'])
    rig.check_fixes(lost=1)   # a reply on its way when the cable was pulled


def test_a_port_missing_at_start_is_opened_once_it_appears(make) -> None:
    rig = make(port_missing=True)
    rig.reopening(lambda: rig.snapshot().port_errors >= 2, 'failed opens')
    snapshot = rig.snapshot()
    assert (snapshot.connected, snapshot.state, snapshot.opens) == (False, 'disconnected', 0)
    assert 'No such file' in snapshot.last_error
    rig.start_emulator()
    rig.clock.advance(rig.link.backoff_max)   # the next attempt is due
    rig.wait_for_fixes(3)
    assert rig.snapshot().opens == 1 and rig.codes()[:6] == ['SA', 'SV', 'ST', 'PA', 'PL', 'PP']
    assert (rig.warnings(), rig.recoveries()) == (['port'], ['port'])
    rig.check_fixes()


# ---------------------------------------------------------------------------------------------
# The speed input

def expected_speed(telegram: str, vx: float, vy: float, omega: float) -> tuple:
    """(vx, vy, omega, absolute) as the emulator decodes them.

    The scanner is at O_b here, so only PV turns the velocity, into the layer frame by the
    heading of the last fix.
    """
    if telegram == 'PV':
        return (*nav200.rotate(vx, vy, HEADING), omega, True)
    return vx, vy, omega if telegram == 'Pw' else None, False


@pytest.mark.parametrize('telegram', ['Pw', 'Pv', 'PV'])
def test_the_speed_telegram_is_sent_only_while_the_feedback_is_fresh(make,
                                                                     telegram: str) -> None:
    config = dataclasses.replace(CONFIG, use_speed_input=True, speed_telegram=telegram,
                                 feedback_timeout=0.3)
    rig = make(config)
    rig.wait_for_fixes(3)
    assert rig.emulator.requests[telegram] == 0 and rig.snapshot().feedback_age is None
    # Only `until` moves the clock here: the feedback is stamped `submitted`. That clock is far
    # from time.monotonic(): feedback stamped on any other would never be fresh.
    submitted = rig.clock.now
    rig.session.submit_feedback(0.5, -0.1, 0.2)
    # A request goes out at most one period of `until` after its poll was decided (so away
    # from both ends of the window, where a poll decided on the other side can land); every
    # poll decided while the feedback is fresh carries it.
    margin = 1.0 / config.rate + 1e-9
    rig.until(lambda: sum(t - submitted > 0.3 + margin for t, _ in rig.link.sent) >= 3,
              'three polls after the feedback aged')
    sent = [(t - submitted, code) for t, code in rig.link.sent]
    speed = [age for age, code in sent if code == telegram]
    assert speed and all(0.0 <= age <= 0.3 + margin for age in speed)
    assert {code for age, code in sent if margin < age < 0.3} == {telegram}
    later = [code for age, code in sent if age > 0.3 + margin]
    assert len(later) >= 3 and set(later) == {'PP'}
    decoded = rig.emulator.last_speed
    vx, vy, omega, absolute = expected_speed(telegram, 0.5, -0.1, 0.2)
    assert (decoded.vx, decoded.vy, decoded.absolute) == (pytest.approx(vx, abs=1e-3),
                                                          pytest.approx(vy, abs=1e-3), absolute)
    assert decoded.omega == (None if omega is None else pytest.approx(omega, abs=2e-4))
    snapshot = rig.snapshot()
    assert (snapshot.speed_requests, snapshot.feedback_messages) == (len(speed), 1)
    sent_speed = snapshot.last_speed_sent
    assert sent_speed[:2] == pytest.approx((vx, vy), abs=1e-3)
    assert sent_speed[2] == (None if omega is None else pytest.approx(omega))
    rig.check_fixes()


def test_pv_needs_a_fresh_fix_for_its_heading(make) -> None:
    config = dataclasses.replace(CONFIG, use_speed_input=True, speed_telegram='PV',
                                 feedback_timeout=0.3)
    rig = make(config)
    rig.wait_for_fixes(3)
    rig.emulator.quality = -1   # no fix from now on: the last heading gets old
    rig.until(lambda: rig.snapshot().last_fix_age > 0.35, 'the last fix to age')
    first = len(rig.requests)
    rig.session.submit_feedback(0.5, 0.0, 0.0)
    rig.until(lambda: len(rig.codes(first)) >= 4, 'polls while the feedback is fresh')
    assert rig.snapshot().feedback_age < 0.3
    assert set(rig.codes(first)) == {'PP'}
    assert rig.snapshot().speed_requests == 0


def test_feedback_that_cannot_be_used_is_counted_and_pp_is_sent(make) -> None:
    config = dataclasses.replace(CONFIG, use_speed_input=True)
    rig = make(config)
    rig.wait_for_fixes(2)
    rig.session.reject_feedback('drive_feedback not used: no traction_joint')
    rig.session.submit_feedback(40.0, 0.0, 0.0)   # 40 m/s does not fit an int16 of mm/s
    rig.wait_for_fixes(3)
    snapshot = rig.snapshot()
    assert snapshot.feedback_errors >= 2 and snapshot.speed_requests == 0
    assert rig.emulator.requests['Pw'] == 0
    assert rig.warnings() == ['feedback']


# ---------------------------------------------------------------------------------------------
# Settings, the clock and stopping

def test_reconfigure_reruns_the_setup_only_for_a_new_layer(make) -> None:
    rig = make(layers=(0, 3))
    rig.wait_for_fixes(3)
    rig.session.reconfigure(dataclasses.replace(CONFIG, min_quality=96))
    low = rig.snapshot().low_quality_fixes
    rig.until(lambda: rig.snapshot().low_quality_fixes >= low + 3, 'fixes below 96 withheld')
    count = len(rig.fixes)
    assert rig.emulator.requests['SA'] == 1
    first = len(rig.requests)
    rig.session.reconfigure(dataclasses.replace(CONFIG, layer=3))
    rig.wait_for_fixes(3)
    assert len(rig.fixes) >= count + 3 and rig.session.config.layer == 3
    assert rig.codes(first)[rig.codes(first).index('SA'):][:4] == ['SA', 'PA', 'PL', 'PP']
    assert rig.emulator.layer == 3 and rig.emulator.requests['SV'] == 1


def test_snapshot_ages_are_on_the_session_clock(make) -> None:
    # The session's clock is far from time.monotonic(): ages on any other would be way off.
    config = dataclasses.replace(CONFIG, use_speed_input=True)
    rig = make(config)
    rig.wait_for_fixes(3)
    rig.session.submit_feedback(0.1, 0.0, 0.0)
    rig.wait_for_fixes(2)
    rig.session.stop()
    snapshot = rig.snapshot()
    # `until` moves the clock one period per slot, and the last slot may have begun.
    period = 1.0 / config.rate
    assert 0.0 <= snapshot.last_fix_age <= period and 0.0 <= snapshot.feedback_age < 0.5
    rig.clock.advance(5.0)
    later = rig.snapshot()
    assert later.last_fix_age == pytest.approx(snapshot.last_fix_age + 5.0, abs=1e-9)
    assert later.feedback_age == pytest.approx(snapshot.feedback_age + 5.0, abs=1e-9)
    assert later.rate == 0.0 and later.rate_events == snapshot.fixes   # none in the window
    with pytest.raises(dataclasses.FrozenInstanceError):
        later.fixes = 0


def test_stop_ends_a_pending_request_at_once(make) -> None:
    rig = make(expire_drops=False)
    rig.wait_for_fixes(2)
    rig.emulator.inject('drop')
    rig.until(lambda: rig.dropped == 1, 'the dropped reply')
    count = len(rig.fixes)
    # The session's clock stands still: only the stop can end the request. How long it takes
    # is a real-time property (a node that shuts down must not wait for a reply).
    start = time.monotonic()
    rig.session.stop()
    assert time.monotonic() - start < 0.5
    assert 'nav200-session' not in {thread.name for thread in threading.enumerate()}
    assert not rig.link.is_open and len(rig.fixes) == count
    # Stopping is no failure of the device.
    snapshot = rig.snapshot()
    assert (snapshot.timeouts, snapshot.consecutive_failures) == (0, 0)


# ---------------------------------------------------------------------------------------------
# The device as it really behaves: slow setup replies, retries, its scan rate, bad fixes

def test_slow_setup_replies_need_the_setup_timeout(make) -> None:
    # The emulator takes 0.6 s of the session's time to acknowledge SA, PA and PL. With the
    # position timeout (0.5 s) for them too, the driver never reaches positioning: it loops
    # on SA.
    short = make(dataclasses.replace(CONFIG, rate=10.0, timeout=0.5, setup_timeout=0.5),
                 slow_setup=0.6)
    short.until(lambda: short.codes().count('SA') >= 3, 'three set-ups')
    snapshot = short.snapshot()
    assert snapshot.fixes == 0 and snapshot.state == 'initialising'
    assert 'PP' not in short.codes() and snapshot.timeouts >= 2
    short.close()
    # With its own timeout (the default: 5 s, as Player) the set-up passes at once.
    rig = make(dataclasses.replace(CONFIG, rate=10.0, timeout=0.5, setup_timeout=5.0),
               slow_setup=0.6)
    rig.wait_for_fixes(5)
    snapshot = rig.snapshot()
    assert (snapshot.state, snapshot.timeouts, snapshot.reinits) == ('positioning', 0, 0)
    assert rig.emulator.requests['SA'] == 1
    rig.check_fixes()


def test_single_bad_replies_are_retried_and_only_repeated_ones_reinitialise(make) -> None:
    rig = make()
    rig.wait_for_fixes(3)
    for _ in range(7):   # seven corrupted replies, each between good ones
        rig.emulator.inject('bad_bcc')
        rig.until(lambda: rig.emulator.pending_faults == 0, 'the bad reply')
        rig.wait_for_fixes(2)
    snapshot = rig.snapshot()
    assert (snapshot.bcc_errors, snapshot.retries, snapshot.reinits) == (7, 7, 0)
    assert rig.emulator.requests['SA'] == 1
    rig.check_fixes()
    # failures_before_reinit (3) in a row: the set-up runs again, once.
    first = len(rig.requests)
    rig.emulator.inject('bad_bcc', count=3)
    rig.until(lambda: rig.emulator.pending_faults == 0, 'the bad replies')
    rig.wait_for_fixes(3)
    snapshot = rig.snapshot()
    assert (snapshot.bcc_errors, snapshot.retries, snapshot.reinits) == (10, 9, 1)
    assert rig.codes(first)[:6] == ['PP', 'PP', 'PP', 'SA', 'PA', 'PL']
    assert rig.emulator.requests['SA'] == 2 and rig.emulator.requests['SV'] == 1


@pytest.mark.parametrize('answer', ['boundary', 'latest'])
def test_an_8_hz_scan_head_polled_at_10_hz_gives_8_new_fixes_a_second(make,
                                                                       answer: str) -> None:
    # A real-time property: the emulator's scan head turns on the wall clock, so the session
    # polls on it too, and the rates are those of the fixes' arrival stamps (time.monotonic).
    rig = make(dataclasses.replace(CONFIG, rate=10.0, timeout=0.5), wall_clock=True,
               scan_period=0.125, scan_answer=answer)
    rig.wait_for_fixes(4)
    start = len(rig.fixes)
    rig.wait_for_fixes(16)   # two seconds of the scan head, a RateMeter window
    snapshot = rig.snapshot()
    stamps = [fix.stamp for fix in rig.fixes[start - 1:]]
    intervals = [b - a for a, b in itertools.pairwise(stamps)]
    rate = len(intervals) / (stamps[-1] - stamps[0])
    assert rate == pytest.approx(8.0, abs=0.7) and snapshot.expected_rate == 8.0
    assert snapshot.rate == pytest.approx(8.0, abs=0.7)
    assert statistics.mean(intervals) == pytest.approx(0.125, abs=0.015)
    if answer == 'latest':
        # Polled every 0.1 s, every fifth request falls in the revolution before: a repeat.
        # The fixes come 0.1 s apart with a gap of 0.2 s every fifth: T is 0.125 on average.
        assert snapshot.repeated_fixes >= 3 and snapshot.polls > snapshot.fixes
        assert snapshot.timeouts == 0 and max(intervals) < 0.25
        assert statistics.median(intervals) == pytest.approx(0.1, abs=0.02)
    else:
        # Each request waits for the next boundary: a regular 0.125 s.
        assert snapshot.repeated_fixes == 0
        assert statistics.median(intervals) == pytest.approx(0.125, abs=0.02)
    rig.check_fixes(lost=snapshot.repeated_fixes)   # each fix published once


def test_implausible_fixes_are_refused(make) -> None:
    rig = make()
    rig.wait_for_fixes(3)
    # A jump of 5 m in one poll: the truck cannot make it (1.5 m/s).
    rig.emulator.offset.target = Pose2D(5.0, 0.0, 0.0)
    rig.until(lambda: rig.snapshot().implausible_fixes >= 3, 'refused jumps')
    count = len(rig.fixes)
    rig.emulator.offset.target = Pose2D(0.0, 0.0, 0.0)
    rig.wait_for_fixes(3)
    assert all(fix.pose.x < 1.0 for fix in rig.fixes[count:])
    assert 'implausible' in rig.warnings() and 'implausible' in rig.recoveries()
    # Outside the workspace: refused however long it lasts.
    refused = rig.snapshot().implausible_fixes
    rig.session.reconfigure(dataclasses.replace(
        CONFIG, limits=dataclasses.replace(CONFIG.limits, x_max=-1.0)))
    rig.until(lambda: rig.snapshot().implausible_fixes >= refused + 5, 'fixes outside')
    count = len(rig.fixes)
    rig.until(lambda: rig.snapshot().implausible_fixes >= refused + 10, 'five more outside')
    assert len(rig.fixes) == count


def test_each_fix_carries_variances_from_its_quality(make) -> None:
    rig = make()
    rig.wait_for_fixes(2)
    assert rig.fixes[-1].variances == pytest.approx(
        fix_variances(95, CONFIG.stddev_xy, CONFIG.stddev_yaw, CONFIG.mount))
