"""Each NAV200 fix checked against the wheels: disagreeing, frozen and mistimed fixes are faults.

`PoseCheck` keeps an *anchor*: the last trusted fix and the wheel odometry
(`core.odometry.WheelOdometry`) at its stamp. A new fix is predicted as the anchor moved by what
the odometry measured since, and

- a fix further from that prediction than `position_margin + slip * d` (d the distance O_b
  rolled since the anchor; `slip` covers the slip angle of Section 5.1 and the wheel's
  slip on the floor) or `heading_margin + slip * (d + turned)` in heading disagrees;
- a fix repeated bit for bit while the wheels moved is frozen (a real scanner's noise never
  repeats all three values on a moving truck);
- fixes whose stamps come faster than T / 2 or slower than 2 T on average over `RATE_WINDOW`
  intervals are mistimed (the laws' gain condition of Section 4 holds for T).

While the fixes agree, each one becomes the anchor. After any fault the anchor stays where it
was, the last trusted pose, and the odometry carries it on: the check trusts the fixes again
only once they have agreed with it for `recovery_time`. So a persistent offset (a wrong
reflector layer) keeps disagreeing and is never taken silently; only `accept` (an operator's
explicit re-localisation) takes the current fix as the truth. Plain Python, no ROS.
"""
from __future__ import annotations

from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass
import math
from typing import Any

from forklift_nav.core.geometry import compose, Pose2D, relative, wrap_angle
from forklift_nav.core.odometry import OdometrySample

RATE_WINDOW = 3          # fix intervals averaged for the rate check (25 Hz: found in 0.12 s)
FROZEN_MOTION = 0.005    # [m or rad] wheel motion beyond which a repeated fix is frozen


@dataclass(frozen=True)
class PoseCheckConfig:
    """The tolerances of the check (names as the node's `pose_check.*` parameters)."""

    position_margin: float    # [m] noise of two fixes and their timing against the wheels
    heading_margin: float     # [rad]
    slip: float               # [m/m, rad/m] what slip may add per metre rolled
    recovery_time: float      # [s] of agreeing fixes before the check trusts them again
    period: float             # [s] T, the expected fix interval

    @classmethod
    def from_params(cls, params: Mapping[str, Any]) -> PoseCheckConfig:
        """From flat parameters, as `core.parameters.CONTROLLER` gives them."""
        return cls(*(float(params[f'pose_check.{name}']) for name in
                     ('position_margin', 'heading_margin', 'slip', 'recovery_time')),
                   period=float(params['period']))


class PoseCheck:
    """Call `check` with every fix and the odometry at its stamp; `fault` says what is wrong."""

    def __init__(self, config: PoseCheckConfig) -> None:
        self.config = config
        self.fault = ''
        self.trusted = True               # the first fix is taken: nothing to compare with
        self.disagreement = 0.0           # [m] of the last fix from its prediction
        self._anchor: tuple[Pose2D, OdometrySample | None] | None = None
        self._previous: tuple[Pose2D, int, OdometrySample | None] | None = None
        self._intervals: deque[float] = deque(maxlen=RATE_WINDOW)
        self._agreeing_since: int | None = None

    def distrust(self) -> None:
        """Something else went wrong (a stale pose or feedback): re-earn trust from the anchor.

        The gap is no fix interval and the fix before it no reference for a repeat.
        """
        self.trusted, self._agreeing_since, self._previous = False, None, None
        self._intervals.clear()

    def accept(self) -> None:
        """Take the next fix as the truth, whatever the anchor says (re-localisation)."""
        self._anchor, self.fault, self.trusted, self._agreeing_since = None, '', True, None

    def check(self, fix: Pose2D, stamp_ns: int, odometry: OdometrySample | None) -> bool:
        """One fix; True when it may drive the truck (no fault, and trusted)."""
        fault = self._timing(stamp_ns) or self._frozen(fix, odometry) or self._disagrees(
            fix, odometry)
        self._previous = (fix, stamp_ns, odometry)
        if fault:
            self.fault, self.trusted, self._agreeing_since = fault, False, None
            return False
        if not self.trusted:
            if self._agreeing_since is None:
                self._agreeing_since = stamp_ns
            if (stamp_ns - self._agreeing_since) * 1e-9 < self.config.recovery_time:
                return False
            self.trusted = True
        self.fault = ''
        self._anchor = (fix, odometry)
        return True

    def _timing(self, stamp_ns: int) -> str:
        if self._previous is None:
            return ''
        interval = (stamp_ns - self._previous[1]) * 1e-9
        if interval <= 0.0:
            return f'pose stamps not increasing ({interval * 1e3:.1f} ms after the last)'
        self._intervals.append(interval)
        if len(self._intervals) < RATE_WINDOW:
            return ''
        mean, period = sum(self._intervals) / RATE_WINDOW, self.config.period
        if not 0.5 * period <= mean <= 2.0 * period:
            return (f'pose rate: fixes at {1.0 / mean:.1f} Hz, expected '
                    f'{1.0 / period:g} Hz (the gains hold for T = {period:g} s)')
        return ''

    def _frozen(self, fix: Pose2D, odometry: OdometrySample | None) -> str:
        if self._previous is None or fix != self._previous[0]:
            return ''
        before = self._previous[2]
        if odometry is None or before is None:
            return ''
        moved = odometry.distance - before.distance
        turned = odometry.turned - before.turned
        if moved > FROZEN_MOTION or turned > FROZEN_MOTION:
            return (f'pose frozen: the same fix again while the wheels moved '
                    f'{moved:.3f} m, {turned:.3f} rad')
        return ''

    def _disagrees(self, fix: Pose2D, odometry: OdometrySample | None) -> str:
        if self._anchor is None:
            self.disagreement = 0.0
            return ''
        anchor, anchor_odometry = self._anchor
        if odometry is None or anchor_odometry is None:
            predicted, rolled = anchor, 0.0
        else:
            predicted = compose(anchor, relative(anchor_odometry.pose, odometry.pose))
            rolled = (odometry.distance - anchor_odometry.distance
                      + odometry.turned - anchor_odometry.turned)
        cfg = self.config
        off = math.hypot(fix.x - predicted.x, fix.y - predicted.y)
        turn = abs(wrap_angle(fix.theta - predicted.theta))
        self.disagreement = off
        if off > cfg.position_margin + cfg.slip * rolled or (
                turn > cfg.heading_margin + cfg.slip * rolled):
            return (f'pose disagrees with the wheels: {off:.3f} m, {turn:.3f} rad from where '
                    f'the odometry puts the truck since the last trusted fix')
        return ''
