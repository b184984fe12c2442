"""Fault episodes and event rates, the bookkeeping behind the nodes' logs and /diagnostics."""
from __future__ import annotations

from manual_clock import ManualClock
import pytest

from forklift_nav.core.health import FaultLog, RateMeter

# --- FaultLog ----------------------------------------------------------------------------

def test_only_the_first_fault_of_an_episode_is_news_but_every_one_counts() -> None:
    faults = FaultLog()
    assert faults.record('timeout', 'no reply for 0.5 s')
    assert not faults.record('timeout', 'no reply for 0.5 s')
    assert not faults.record('timeout', 'no reply again')
    assert faults.count('timeout') == 3
    assert faults.active == {'timeout': 'no reply again'}          # the latest message


def test_clearing_ends_the_episode_and_the_next_fault_starts_a_new_one() -> None:
    faults = FaultLog()
    assert not faults.clear('port')                                # nothing to end
    faults.record('port', 'cannot open /dev/nav200')
    assert faults.clear('port')
    assert not faults.clear('port') and faults.active == {}
    assert faults.record('port', 'cannot open /dev/nav200')        # news again
    assert faults.count('port') == 2                               # counts survive episodes


def test_fault_kinds_are_independent() -> None:
    faults = FaultLog()
    assert faults.record('bcc', 'bad checksum')
    assert faults.record('timeout', 'no reply')
    faults.clear('bcc')
    assert not faults.record('timeout', 'no reply')                # still the same episode
    assert faults.active.keys() == {'timeout'}
    assert (faults.count('bcc'), faults.count('timeout'), faults.count('never')) == (1, 2, 0)


# --- RateMeter ---------------------------------------------------------------------------

def test_a_steady_rate_is_measured() -> None:
    clock = ManualClock()
    meter = RateMeter(window=2.0, clock=clock)
    for _ in range(31):
        meter.tick()
        clock.advance(0.1)
    clock.advance(-0.1)                                            # right after the last tick
    assert meter.rate() == pytest.approx(10.0)
    assert meter.total == 31


def test_fewer_than_two_events_in_the_window_is_no_rate() -> None:
    clock = ManualClock()
    meter = RateMeter(window=2.0, clock=clock)
    assert meter.rate() == 0.0
    meter.tick()
    assert meter.rate() == 0.0
    meter.tick()                                                   # at the same instant
    assert meter.rate() == 0.0
    clock.advance(2.5)                                             # both out of the window
    meter.tick()
    assert meter.rate() == 0.0
    assert meter.total == 3


def test_the_rate_falls_when_events_stop_and_only_the_window_counts() -> None:
    clock = ManualClock()
    meter = RateMeter(window=2.0, clock=clock)
    for _ in range(5):                                             # 5 events, 0.1 s apart
        meter.tick()
        clock.advance(0.1)
    clock.advance(0.6)                                             # then silence: 1.1 s on
    assert meter.rate() == pytest.approx(4 / 1.1)                  # 4 intervals, 1.1 s
    clock.advance(0.95)
    assert meter.rate() == pytest.approx(3 / 1.95)                 # the first fell out
    clock.advance(1.0)
    assert meter.rate() == 0.0                                     # all of them
    for _ in range(3):                                             # back, at 20 Hz
        meter.tick()
        clock.advance(0.05)
    clock.advance(-0.05)
    assert meter.rate() == pytest.approx(20.0)
