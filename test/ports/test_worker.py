"""The worker thread of the device sessions: it stops when told and wakes a select at once."""
import select
import threading
import time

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
