"""An offset that grows in over time: the NAV200 emulator's pose offset of the fault drills.

`OffsetRamp` holds the offset the emulated fixes are given (`forklift_nav.nav200.emulator`):
set to a new `target`, it moves there from where it was, linearly over `ramp` seconds (0: at
once), on the monotonic clock (or the `clock` it is given). A drill that grows an offset in
(`pose_offset` with `ramp`, `forklift_nav.tools.drill`) so tests a check that must add small
steps up. Plain Python.
"""
from __future__ import annotations

from collections.abc import Callable
import time

from forklift_nav.core.geometry import Pose2D

__all__ = ['OffsetRamp']


class OffsetRamp:
    """`target` (settable) and `now()`, the offset on its way there."""

    def __init__(self, ramp: float = 0.0, clock: Callable[[], float] = time.monotonic) -> None:
        self.ramp = ramp
        self._clock = clock
        self._target = self._start = Pose2D(0.0, 0.0, 0.0)
        self._since = clock()

    @property
    def target(self) -> Pose2D:
        """The offset the ramp goes to."""
        return self._target

    @target.setter
    def target(self, value: Pose2D) -> None:
        self._start, self._target, self._since = self.now(), value, self._clock()

    def now(self) -> Pose2D:
        """The offset at this moment."""
        share = 1.0 if self.ramp <= 0.0 else min(1.0, (self._clock() - self._since) / self.ramp)
        return Pose2D(*(a + share * (b - a) for a, b in zip(self._start, self._target,
                                                            strict=True)))
