"""`Nav200Session` against the real emulator on a pseudo-terminal, without ROS or DDS.

The emulated truck moves 1 cm in x per position reply, so every fix names the reply it came
from, and the emulator's own log (`sent_positions`, its request lines) is the truth: which
replies were intact, what was asked and when. Time jumps use a clock the test moves forward;
they are made from `on_fix`, in the session's worker between two polls, so that no reply
timeout is cut short by them.
"""
from __future__ import annotations

from collections.abc import Callable, Iterator
import dataclasses
import itertools
import os
import statistics
import threading
import time

import pytest
from waiting import wait_until

from forklift_nav import nav200
from forklift_nav.core.geometry import Pose2D
from forklift_nav.nav200.driver_config import DriverConfig
from forklift_nav.nav200.emulator import Nav200Emulator
from forklift_nav.nav200.fix_checks import fix_variances
from forklift_nav.nav200.session import Fix, LOG_INTERVAL, Nav200Session
from forklift_nav.nav200.session_snapshot import SessionSnapshot
from forklift_nav.ports.serial_link import SerialLink

TIMEOUT = 0.2  # the reply timeout in these tests (the driver's default is 0.5 s)
# Fast polls and short setup replies: short tests (the driver's setup timeout is 5 s).
CONFIG = DriverConfig.defaults(rate=40.0, timeout=TIMEOUT, setup_timeout=TIMEOUT)
HEADING = 0.5


class SteppedClock:
    """The monotonic clock plus an offset that only grows (a jump forward in time)."""

    def __init__(self, offset: float = 0.0) -> None:
        self.offset = offset

    def __call__(self) -> float:
        return time.monotonic() + self.offset


class Rig:
    """One emulator, one session on it, and everything the session hands out."""

    def __init__(self, path: str, clock: SteppedClock, config: DriverConfig) -> None:
        self.path, self.clock = path, clock
        self.requests: list[tuple[float, str]] = []  # (time.monotonic(), code) as received
        self.fixes: list[Fix] = []
        self.logs: list[tuple[str, str]] = []
        self._at_next_fix: list[Callable[[], None]] = []
        self.emulator: Nav200Emulator | None = None
        self.link = SerialLink(path, 19200, 'even', backoff_initial=0.05, backoff_max=0.2,
                               clock=clock)
        self.session = Nav200Session(self.link, config, self._on_fix, stamp_clock=time.monotonic,
                                     log=lambda level, line: self.logs.append((level, line)),
                                     clock=clock)

    def start_emulator(self, **options: object) -> Nav200Emulator:
        counter = itertools.count(1)
        self.emulator = Nav200Emulator(lambda: (0.01 * next(counter), 2.0, HEADING), self.path,
                                       log=self._on_line, **options).start()
        return self.emulator

    def _on_line(self, line: str) -> None:
        if line.startswith('<- '):
            self.requests.append((time.monotonic(), line.split()[1]))

    def _on_fix(self, fix: Fix) -> None:
        self.fixes.append(fix)
        while self._at_next_fix:
            self._at_next_fix.pop(0)()

    def at_next_fix(self, action: Callable[[], None]) -> None:
        """Run `action` in the worker right after the next fix, and wait until it ran."""
        done = threading.Event()
        self._at_next_fix.append(lambda: (action(), done.set()))
        assert done.wait(5.0), 'no fix arrived'

    def jump(self, seconds: float) -> None:
        """Move the session's clock forward between two polls."""
        self.at_next_fix(lambda: setattr(self.clock, 'offset', self.clock.offset + seconds))

    def codes(self, start: int = 0) -> list[str]:
        return [code for _, code in self.requests[start:]]

    def snapshot(self) -> SessionSnapshot:
        return self.session.snapshot()

    def wait_for_fixes(self, count: int, timeout: float = 10.0) -> None:
        """Wait until `count` more fixes arrived."""
        target = len(self.fixes) + count
        wait_until(lambda: len(self.fixes) >= target, f'{count} more fixes', timeout)

    def warnings(self) -> list[str]:
        return [line.split(':')[0] for level, line in self.logs if level == 'warn']

    def recoveries(self) -> list[str]:
        return [line.split(':')[0] for level, line in self.logs if level == 'info']

    def check_fixes(self, lost: int = 0) -> None:
        """Every fix is one intact reply, each at most once and in order.

        At most `lost` intact replies sent before the last fix are missing.
        """
        # The fixes first: a reply sent after them cannot be one of them, while a fix taken
        # after the replies could come from a reply sent in between (the worker runs on).
        fixes = list(self.fixes)
        sent = list(self.emulator.sent_positions)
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
        entry = sent[published[-1]]
        assert -0.005 <= fixes[-1].stamp - entry.written < 0.25      # stamped on arrival

    def close(self) -> None:
        self.session.stop()
        if self.emulator is not None:
            self.emulator.stop()


@pytest.fixture
def make(tmp_path) -> Iterator[Callable[..., Rig]]:
    """`make(config, clock=..., **emulator_options)`: an emulator and a session, started.

    `port_missing=True` starts no emulator. At teardown all are stopped, and their threads and
    ptys gone.
    """
    made: list[Rig] = []

    def factory(config: DriverConfig = CONFIG, *, clock: SteppedClock | None = None,
                port_missing: bool = False, **emulator_options: object) -> Rig:
        rig = Rig(str(tmp_path / f'nav200_{len(made)}'), clock or SteppedClock(), config)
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
    rig = make(dataclasses.replace(CONFIG, rate=20.0, timeout=0.5))
    rig.wait_for_fixes(25)
    polled = [t for t, code in rig.requests if code == 'PP']
    assert statistics.median(b - a for a, b in itertools.pairwise(polled[-20:])) \
        == pytest.approx(0.05, abs=0.005)
    assert rig.snapshot().rate == pytest.approx(20.0, rel=0.1)
    # A reply 0.15 s late (within the timeout) costs three slots; they are not made up for
    # with a burst of requests.
    rig.emulator.inject('slow', delay=0.15)
    wait_until(lambda: rig.emulator.pending_faults == 0, 'the slow reply')
    first = len(rig.requests)
    rig.wait_for_fixes(6)
    after = [t for t, code in rig.requests[first - 1:] if code == 'PP']
    assert min(b - a for a, b in itertools.pairwise(after)) > 0.03, after
    assert rig.emulator.requests['SA'] == 1  # late but in time: no failure


# ---------------------------------------------------------------------------------------------
# Faults: counted, logged once, never published

# case: emulator fault, count, other inject() arguments, snapshot counter, logged fault kind,
# whether the request failed (and is retried: fewer than failures_before_reinit in a row)
FAULTS = {
    'no_fix': ('quality', 3, {'quality': -1}, 'invalid_fixes', 'no_fix', False),
    'no_fix_2': ('quality', 2, {'quality': -2}, 'invalid_fixes', 'no_fix', False),
    'low_quality': ('quality', 3, {'quality': 49}, 'low_quality_fixes', 'low_quality', False),
    'bad_bcc': ('bad_bcc', 2, {}, 'bcc_errors', 'bcc', True),
    'error': ('error', 2, {}, 'device_errors', 'device_error', True),
    'drop': ('drop', 2, {}, 'timeouts', 'timeout', True),
    'slow': ('slow', 1, {'delay': 1.5 * TIMEOUT}, 'timeouts', 'timeout', True),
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
    wait_until(lambda: rig.emulator.pending_faults == 0, f'the {case} faults')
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
    wait_until(lambda: rig.emulator.pending_faults == 0, f'the {fault} replies')
    rig.wait_for_fixes(3)
    sent = list(rig.emulator.sent_positions)[first:]
    assert [e.fault for e in sent[:5]] == [fault] * 5 and all(e.intact for e in sent[:5])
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
    rig = make()
    rig.wait_for_fixes(3)
    # A poll and the PL after its timeout, then four standby requests of the new set-up go
    # unanswered: 6 x TIMEOUT.
    rig.emulator.inject('drop', count=6, any_reply=True)
    wait_until(lambda: rig.snapshot().consecutive_failures >= 3, 'three failures in a row')
    assert rig.snapshot().state == 'initialising'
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
            rig.jump(LOG_INTERVAL)   # the session's clock only: this test takes a second
        rig.emulator.inject('drop')
        wait_until(lambda: rig.emulator.pending_faults == 0, 'the dropped reply')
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
    wait_until(lambda: not rig.snapshot().connected, 'the link to close')
    wait_until(lambda: rig.snapshot().port_errors >= 3, 'failed re-opens')
    snapshot, count = rig.snapshot(), len(rig.fixes)
    assert snapshot.state == 'disconnected' and 'cannot open' in snapshot.last_error
    time.sleep(0.2)  # nothing to wait for: no fix may come
    assert len(rig.fixes) == count, 'a fix without a port'
    first = len(rig.requests)
    rig.emulator.replug()
    rig.wait_for_fixes(3)
    snapshot = rig.snapshot()
    assert (snapshot.connected, snapshot.opens, snapshot.state) == (True, 2, 'positioning')
    # A new opening may be a new device: the version is asked again.
    assert rig.codes(first)[:6] == ['SA', 'SV', 'ST', 'PA', 'PL', 'PP']
    assert (rig.warnings(), rig.recoveries()) == (['port'], ['port'])
    rig.check_fixes(lost=1)   # a reply on its way when the cable was pulled


def test_a_port_missing_at_start_is_opened_once_it_appears(make) -> None:
    rig = make(port_missing=True)
    wait_until(lambda: rig.snapshot().port_errors >= 2, 'failed opens')
    snapshot = rig.snapshot()
    assert (snapshot.connected, snapshot.state, snapshot.opens) == (False, 'disconnected', 0)
    assert 'No such file' in snapshot.last_error
    rig.start_emulator()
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
    # Far from time.monotonic(): feedback stamped on any other clock than the session's would
    # be 1000 s old, and never used.
    config = dataclasses.replace(CONFIG, use_speed_input=True, speed_telegram=telegram,
                                 feedback_timeout=0.3)
    rig = make(config, clock=SteppedClock(1000.0))
    rig.wait_for_fixes(3)
    assert rig.emulator.requests[telegram] == 0 and rig.snapshot().feedback_age is None
    submitted = time.monotonic()
    rig.session.submit_feedback(0.5, -0.1, 0.2)
    wait_until(lambda: rig.snapshot().feedback_age > 0.35, 'the feedback to age')
    wait_until(lambda: sum(t > submitted + 0.35 for t, _ in rig.requests) >= 3,
               'three polls after the feedback aged')
    speed = [t for t, code in rig.requests if code == telegram]
    assert speed and all(submitted < t < submitted + 0.3 + 0.05 for t in speed)
    # Every poll while the feedback is fresh carries it (away from both ends of the window,
    # where a poll decided on the other side can land); how many fit is the scheduler's.
    fresh = [code for t, code in rig.requests if submitted + 0.1 < t < submitted + 0.25]
    assert set(fresh) <= {telegram}
    later = [code for t, code in rig.requests if t > submitted + 0.35]
    assert len(later) >= 3 and set(later) == {'PP'}
    decoded = rig.emulator.last_speed
    vx, vy, omega, absolute = expected_speed(telegram, 0.5, -0.1, 0.2)
    assert (decoded.vx, decoded.vy, decoded.absolute) == (pytest.approx(vx, abs=1e-3),
                                                          pytest.approx(vy, abs=1e-3), absolute)
    assert decoded.omega == (None if omega is None else pytest.approx(omega, abs=2e-4))
    snapshot = rig.snapshot()
    assert (snapshot.speed_requests, snapshot.feedback_messages) == (len(speed), 1)
    sent = snapshot.last_speed_sent
    assert sent[:2] == pytest.approx((vx, vy), abs=1e-3)
    assert sent[2] == (None if omega is None else pytest.approx(omega))
    rig.check_fixes()


def test_pv_needs_a_fresh_fix_for_its_heading(make) -> None:
    config = dataclasses.replace(CONFIG, use_speed_input=True, speed_telegram='PV',
                                 feedback_timeout=0.3)
    rig = make(config)
    rig.wait_for_fixes(3)
    rig.emulator.quality = -1   # no fix from now on: the last heading gets old
    wait_until(lambda: rig.snapshot().last_fix_age > 0.35, 'the last fix to age')
    first = len(rig.requests)
    rig.session.submit_feedback(0.5, 0.0, 0.0)
    wait_until(lambda: len(rig.codes(first)) >= 4, 'polls while the feedback is fresh')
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
    wait_until(lambda: rig.snapshot().low_quality_fixes >= low + 3, 'fixes below 96 withheld')
    count = len(rig.fixes)
    assert rig.emulator.requests['SA'] == 1
    first = len(rig.requests)
    rig.session.reconfigure(dataclasses.replace(CONFIG, layer=3))
    rig.wait_for_fixes(3)
    assert len(rig.fixes) >= count + 3 and rig.session.config.layer == 3
    assert rig.codes(first)[rig.codes(first).index('SA'):][:4] == ['SA', 'PA', 'PL', 'PP']
    assert rig.emulator.layer == 3 and rig.emulator.requests['SV'] == 1


def test_snapshot_ages_are_on_the_session_clock(make) -> None:
    config = dataclasses.replace(CONFIG, use_speed_input=True)
    rig = make(config, clock=SteppedClock(-50.0))
    rig.wait_for_fixes(3)
    rig.session.submit_feedback(0.1, 0.0, 0.0)
    rig.wait_for_fixes(2)
    rig.session.stop()
    snapshot = rig.snapshot()
    assert 0.0 <= snapshot.last_fix_age < 0.2 and 0.0 <= snapshot.feedback_age < 0.5
    rig.clock.offset += 5.0
    later = rig.snapshot()
    assert later.last_fix_age == pytest.approx(snapshot.last_fix_age + 5.0, abs=0.05)
    assert later.feedback_age == pytest.approx(snapshot.feedback_age + 5.0, abs=0.05)
    assert later.rate == 0.0 and later.rate_events == snapshot.fixes   # none in the window
    with pytest.raises(dataclasses.FrozenInstanceError):
        later.fixes = 0


def test_stop_ends_a_pending_request_at_once(make) -> None:
    rig = make(dataclasses.replace(CONFIG, timeout=5.0))
    rig.wait_for_fixes(2)
    rig.emulator.inject('drop')
    wait_until(lambda: rig.emulator.pending_faults == 0, 'the dropped reply')
    count = len(rig.fixes)
    start = time.monotonic()
    rig.session.stop()
    assert time.monotonic() - start < 0.5
    assert not rig.link.is_open and len(rig.fixes) == count
    # Stopping is no failure of the device.
    snapshot = rig.snapshot()
    assert (snapshot.timeouts, snapshot.consecutive_failures) == (0, 0)


# ---------------------------------------------------------------------------------------------
# The device as it really behaves: slow setup replies, retries, its scan rate, bad fixes

def test_slow_setup_replies_need_the_setup_timeout(make) -> None:
    # The emulator takes 0.8 s to acknowledge SA, PA and PL. With the position timeout for
    # them too (the old behaviour) the driver never reaches positioning and loops on SA.
    short = make(dataclasses.replace(CONFIG, rate=10.0, timeout=0.5, setup_timeout=0.5),
                 setup_delay=0.8)
    time.sleep(3.0)
    snapshot = short.snapshot()
    assert snapshot.fixes == 0 and snapshot.state == 'initialising'
    assert short.codes().count('SA') >= 3 and 'PP' not in short.codes()
    short.close()
    # With its own timeout (the default: 5 s, as Player) the set-up passes at once.
    rig = make(dataclasses.replace(CONFIG, rate=10.0, timeout=0.5, setup_timeout=5.0),
               setup_delay=0.8)
    rig.wait_for_fixes(5, timeout=15.0)
    snapshot = rig.snapshot()
    assert (snapshot.state, snapshot.timeouts, snapshot.reinits) == ('positioning', 0, 0)
    assert rig.emulator.requests['SA'] == 1
    rig.check_fixes()


def test_single_bad_replies_are_retried_and_only_repeated_ones_reinitialise(make) -> None:
    rig = make()
    rig.wait_for_fixes(3)
    for _ in range(7):   # seven corrupted replies, each between good ones
        rig.emulator.inject('bad_bcc')
        wait_until(lambda: rig.emulator.pending_faults == 0, 'the bad reply')
        rig.wait_for_fixes(2)
    snapshot = rig.snapshot()
    assert (snapshot.bcc_errors, snapshot.retries, snapshot.reinits) == (7, 7, 0)
    assert rig.emulator.requests['SA'] == 1
    rig.check_fixes()
    # failures_before_reinit (3) in a row: the set-up runs again, once.
    first = len(rig.requests)
    rig.emulator.inject('bad_bcc', count=3)
    wait_until(lambda: rig.emulator.pending_faults == 0, 'the bad replies')
    rig.wait_for_fixes(3)
    snapshot = rig.snapshot()
    assert (snapshot.bcc_errors, snapshot.retries, snapshot.reinits) == (10, 9, 1)
    assert rig.codes(first)[:6] == ['PP', 'PP', 'PP', 'SA', 'PA', 'PL']
    assert rig.emulator.requests['SA'] == 2 and rig.emulator.requests['SV'] == 1


@pytest.mark.parametrize('answer', ['boundary', 'latest'])
def test_an_8_hz_scan_head_polled_at_10_hz_gives_8_new_fixes_a_second(make,
                                                                       answer: str) -> None:
    rig = make(dataclasses.replace(CONFIG, rate=10.0, timeout=0.5), scan_period=0.125,
               scan_answer=answer)
    rig.wait_for_fixes(4)
    start = len(rig.fixes)
    time.sleep(3.0)
    rate = (len(rig.fixes) - start) / 3.0
    snapshot = rig.snapshot()
    assert rate == pytest.approx(8.0, abs=0.7) and snapshot.expected_rate == 8.0
    assert snapshot.rate == pytest.approx(8.0, abs=0.7)
    stamps = [fix.stamp for fix in rig.fixes[start:]]
    intervals = [b - a for a, b in itertools.pairwise(stamps)]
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
    wait_until(lambda: rig.snapshot().implausible_fixes >= 3, 'refused jumps')
    count = len(rig.fixes)
    rig.emulator.offset.target = Pose2D(0.0, 0.0, 0.0)
    rig.wait_for_fixes(3)
    assert all(fix.pose.x < 1.0 for fix in rig.fixes[count:])
    assert 'implausible' in rig.warnings() and 'implausible' in rig.recoveries()
    # Outside the workspace: refused however long it lasts.
    refused = rig.snapshot().implausible_fixes
    rig.session.reconfigure(dataclasses.replace(
        CONFIG, limits=dataclasses.replace(CONFIG.limits, x_max=-1.0)))
    wait_until(lambda: rig.snapshot().implausible_fixes >= refused + 5, 'fixes outside')
    count = len(rig.fixes)
    time.sleep(0.3)
    assert len(rig.fixes) == count


def test_each_fix_carries_variances_from_its_quality(make) -> None:
    rig = make()
    rig.wait_for_fixes(2)
    assert rig.fixes[-1].variances == pytest.approx(
        fix_variances(95, CONFIG.stddev_xy, CONFIG.stddev_yaw, CONFIG.mount))
