"""`ProgressChecker`: is the laws' drive getting anywhere (the role of Nav2's progress checker).

A drive that has not brought rho below `SHARE` of its best for `progress_timeout` is stuck:
the controller then docks by the final approach's measured moves, whatever the distance, so
that no start can keep the truck circling.
"""
from __future__ import annotations

import math

__all__ = ['SHARE', 'ProgressChecker']

SHARE = 0.9          # of the best rho so far: less is progress


class ProgressChecker:
    """Counts the samples since rho last fell below `SHARE` of its best."""

    def __init__(self) -> None:
        self.best_rho = math.inf
        self.samples = 0

    def reset(self, rho: float) -> None:
        """A drive starts at rho [m]."""
        self.best_rho, self.samples = rho, 0

    def stuck(self, rho: float, period: float, timeout: float) -> bool:
        """One sample at rho; True once `timeout` [s] of samples (each `period`) made none."""
        if rho < SHARE * self.best_rho:
            self.best_rho, self.samples = rho, 0
            return False
        self.samples += 1
        return self.samples * period >= timeout
