"""The worker thread of the device sessions: it stops when told and wakes a select at once."""
import os
import select
import threading
import time

import pytest

from forklift_nav.ports.worker import Worker


def test_a_wake_ends_a_select_on_the_wake_fd_at_once():
    woken = threading.Event()

    def loop() -> None:
        while not worker.stopping:
            if select.select([worker.wake_fd], [], [], 5.0)[0]:
                worker.drain()
                woken.set()

    worker = Worker(loop, 'test-worker')
    worker.start()
    t0 = time.monotonic()
    worker.wake()
    assert woken.wait(1.0) and time.monotonic() - t0 < 0.5
    worker.stop()
    assert worker.stopping


def test_stop_ends_a_sleeping_loop_and_is_idempotent():
    ended = threading.Event()

    def loop() -> None:
        while not worker.wait(10.0):
            pass
        ended.set()

    worker = Worker(loop, 'test-worker')
    worker.start()
    t0 = time.monotonic()
    worker.stop()
    worker.stop()
    assert ended.is_set() and time.monotonic() - t0 < 1.0


def calling_worker() -> Worker:
    """A worker whose loop is the emulators': a select on the wake-up, then the queued calls."""
    def loop() -> None:
        while not worker.stopping:
            select.select([worker.wake_fd], [], [], 5.0)
            worker.drain()
            worker.run_calls()

    worker = Worker(loop, 'test-worker')
    return worker


def test_a_call_runs_in_the_thread_at_once_and_its_error_reaches_the_caller():
    worker = calling_worker()
    worker.start()
    ran_in: list[str] = []
    t0 = time.monotonic()
    assert worker.call(lambda: ran_in.append(threading.current_thread().name))
    assert ran_in == ['test-worker'] and time.monotonic() - t0 < 1.0   # woken, not polled

    def fail() -> None:
        raise ValueError('refused')

    with pytest.raises(ValueError, match='refused'):
        worker.call(fail)
    assert worker.call(lambda: ran_in.append('still serving'))        # the loop lives on
    worker.stop()
    assert ran_in[-1] == 'still serving'


def test_without_a_running_thread_a_call_runs_in_the_caller():
    worker = calling_worker()
    ran_in: list[str] = []
    here = threading.current_thread().name
    assert worker.call(lambda: ran_in.append(threading.current_thread().name))   # not started
    worker.start()
    worker.stop()
    assert worker.call(lambda: ran_in.append(threading.current_thread().name))   # stopped
    assert ran_in == [here, here]


def test_a_call_from_the_thread_itself_runs_at_once():
    inner: list[bool] = []
    worker = calling_worker()
    worker.start()
    assert worker.call(lambda: inner.append(worker.call(lambda: None, timeout=5.0)))
    worker.stop()
    assert inner == [True]


def test_a_call_queued_while_the_loop_ends_still_runs_in_the_thread():
    woken = threading.Event()

    def loop() -> None:            # wakes on the call but never runs it; ends on stop
        select.select([worker.wake_fd], [], [], 10.0)
        woken.set()
        worker.wait(10.0)

    worker = Worker(loop, 'test-worker')
    worker.start()
    ran_in: list[str] = []
    results: list[bool] = []
    caller = threading.Thread(target=lambda: results.append(
        worker.call(lambda: ran_in.append(threading.current_thread().name), timeout=10.0)))
    caller.start()
    assert woken.wait(5.0)          # the call is queued (its wake-up came)
    assert not ran_in
    worker.stop()
    caller.join(5.0)
    assert results == [True] and ran_in == ['test-worker']


def test_a_wake_after_stop_writes_to_no_other_file():
    """The stopped worker's pipe numbers are free again: a late wake must not write there."""
    worker = Worker(lambda: None, 'test-worker')
    worker.start()
    worker.stop()
    read_fd, write_fd = os.pipe()          # the lowest free numbers: likely the old pipe's
    try:
        os.set_blocking(read_fd, False)
        worker.wake()
        with pytest.raises(BlockingIOError):
            os.read(read_fd, 1)
    finally:
        os.close(read_fd)
        os.close(write_fd)
