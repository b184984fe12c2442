"""Wrong fixes for the supervised Monte Carlo: an offset that jumps in or grows in.

`FixOffset` is a `sim.closed_loop.Disturbance`: from its onset (a time, or the first sample at
which the truck stands in its final approach, as a drill's `at: standing`) it adds an offset to
each truck's fixes, grown in linearly over `ramp` seconds. The offset is given along and
across the truck and in heading, turned into `map` by each truck's true heading at the onset,
so that one value means the same to every truck of a batch. `onset` and `size_at` say when it
began and how large it was at a time, for the detection figures
(`benchmarks/pose_integrity.py`). Plain numpy, no ROS.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from forklift_nav.core.modes import Mode
from forklift_nav.sim.plant import Truck

__all__ = ['STANDING', 'FixOffset']

STANDING = 'standing'
# The final approach's stands: O_b still, the fixes averaged.
_STANDS = (Mode.HOLDING, Mode.SETTLING)


@dataclass
class FixOffset:
    """An offset of the fixes along and across the truck [m] and in heading [rad]."""

    n: int                            # trucks in the batch
    along: float = 0.0
    across: float = 0.0
    dtheta: float = 0.0
    at: float | str = 0.0             # [s] or STANDING
    ramp: float = 0.0                 # [s] to grow to the full offset (0: a jump)
    onset: npt.NDArray[np.float64] = field(init=False)
    _map: npt.NDArray[np.float64] = field(init=False)

    def __post_init__(self) -> None:
        self.onset = np.full(self.n, np.nan)
        self._map = np.zeros((3, self.n))

    def __call__(self, t: float, active: np.ndarray, truck: Truck,
                 controllers: Sequence[Any]) -> np.ndarray:
        """The offsets of the active trucks' fixes at sample time t."""
        heading = truck.pose[2]
        for j, i in enumerate(active.tolist()):
            if not np.isnan(self.onset[i]):
                continue
            due = (controllers[j].mode in _STANDS if self.at == STANDING
                   else t >= float(self.at))
            if due:
                c, s = np.cos(heading[j]), np.sin(heading[j])
                self.onset[i] = t
                self._map[:, i] = (c * self.along - s * self.across,
                                   s * self.along + c * self.across, self.dtheta)
        return self._map[:, active] * self.share(t - self.onset[active])

    def share(self, since: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """How much of the offset is in, `since` [s] after the onset (0 before it)."""
        since = np.nan_to_num(since, nan=-1.0)
        if self.ramp <= 0.0:
            return (since >= 0.0).astype(float)
        return np.clip(since / self.ramp, 0.0, 1.0)
