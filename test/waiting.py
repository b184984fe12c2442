"""The one wait of the tests: a condition with a deadline, never a fixed sleep.

`step` is what the test does between two looks (spin a node, feed a link, or a 5 ms sleep);
`detail` says what was seen, for the failure. No rclpy here.
"""
from __future__ import annotations

from collections.abc import Callable
import time
from typing import TypeVar

T = TypeVar('T')
POLL = 0.005                 # [s] between two looks when the test has nothing else to do


def pause() -> None:
    """The default step: a short sleep."""
    time.sleep(POLL)


def wait_until(condition: Callable[[], T], what: str, timeout: float = 10.0,
               step: Callable[[], object] = pause, detail: Callable[[], str] | None = None) -> T:
    """Do `step` until `condition()` is truthy; its value.

    After `timeout` seconds an AssertionError names `what` (and `detail()`).
    """
    deadline = time.monotonic() + timeout
    while not (result := condition()):
        if time.monotonic() > deadline:
            seen = f': {detail()}' if detail is not None else ''
            raise AssertionError(f'timed out after {timeout:g} s waiting for {what}{seen}')
        step()
    return result
