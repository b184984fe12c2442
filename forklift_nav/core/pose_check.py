"""Each NAV200 fix checked against the wheels: inconsistent, frozen and mistimed fixes are faults.

`PoseCheck` keeps its own estimate of O_b in `map`: a Kalman filter that the wheel odometry
(`core.odometry.WheelOdometry`) moves from fix to fix and the fixes correct. What it allows for
is a noise and slip model (`PoseCheckConfig`, docs/pose_integrity.md derives every number):

- the fixes' noise (`pose_noise.sigma_*`), and their timing: a stamp off by `stamp_jitter`
  puts the fix v `stamp_jitter` along the truck's motion, so the check is tight at standstill
  and looser at speed;
- the wheel's slip along the truck, `wheel_slip` per metre rolled, and in heading per metre
  and `heading_slip` per radian turned;
- the slip angle of Section 5.1 while the truck turns: O_b moves up to `slip_angle` off its
  heading, to the side the turn's sign gives (the odometry knows it), so the filter expects
  half of it on that side, give or take the other half.

Every fix is first held back for `LAG` fixes: it is tested against the estimate that has not
seen it, and fused only when it leaves the queue. So no fix drags the estimate towards itself
before it has been judged, and an offset that comes in while the truck stands meets an
estimate that does not move. Two tests accumulate the innovations (fix minus prediction):

- a window test: the mean innovation of the newest 1, 2 and `LAG` fixes against the estimate
  before them, chi-square with 3 degrees of freedom against the covariance the model predicts
  (`WINDOW_LIMIT`, a false alarm per test of `FALSE_ALARM`);
- a two-sided CUSUM of each fused innovation, normalised, along and across the truck and in
  heading (`CUSUM_SLACK`, `CUSUM_LIMIT`): a drift that each fix passes alone still adds up.

A fix that fails either is a fault. From then on no fix is fused: the estimate is only carried
by the odometry. The check trusts the fixes again once they have passed for `recovery_time`
and, after a failed test, once their mean over that time also rules out the offset that failed
(at the same chi-square limit): the estimate carried through a stop may be too uncertain to
see the offset again, and then the fixes must show that it is gone. So a persistent offset is
never taken; `accept` (an operator's explicit re-localisation) takes the next fix as the
truth. A fix repeated bit for bit while the wheels
moved is frozen; fixes whose stamps come faster than T / 2 or slower than 2 T on average over
`RATE_WINDOW` intervals are mistimed (the laws' gain condition of Section 4 holds for T).
Plain Python, no ROS.
"""
from __future__ import annotations

from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass
import math
from typing import Any, NamedTuple

from forklift_nav.core.covariance import add, along_across, Cov, kalman_update, mahalanobis
from forklift_nav.core.geometry import compose, Pose2D, relative, wrap_angle
from forklift_nav.core.odometry import OdometrySample

__all__ = [
    'CUSUM_LIMIT',
    'CUSUM_SLACK',
    'FALSE_ALARM',
    'LAG',
    'WINDOW_LIMIT',
    'PoseCheck',
    'PoseCheckConfig',
    'chi2_3_limit',
    'cusum_limit',
]

RATE_WINDOW = 3          # fix intervals averaged for the rate check (25 Hz: found in 0.12 s)
FROZEN_MOTION = 0.005    # [m or rad] wheel motion beyond which a repeated fix is frozen
LAG = 4                  # fixes held back before they are fused (0.5 s at 8 Hz)
WINDOWS = (1, 2, LAG)    # the newest fixes whose mean innovation is tested
# A false alarm per window test: some 10^5 fixes in the supervised Monte Carlo of the tests,
# three tests each, so that all of them together raise one false alarm in some 3000 such runs.
FALSE_ALARM = 1e-9
# The CUSUM takes each fused innovation in units of its predicted sigma. An honest run's
# mean stays within 1 sigma (the slip angle's half-range is one sigma of the model per metre,
# docs/pose_integrity.md), so a slack of 1.5 leaves it drifting down; the limit gives one false
# alarm per CUSUM_RUN fixes of N(0, 1) innovations on each of its six sides.
CUSUM_SLACK = 1.5
CUSUM_RUN = 1e9
# [rad/s] a turn this fast, or faster, may slip by the whole slip angle (Section 5.1:
# sgn(dtheta/dt)), a slower one by its share of it: a sign with no threshold, but any real slip
# angle falls to zero with the turn (the simulated truck's tanh(rate / 0.01 rad/s) is always
# inside 0.15 rate / TURNING, docs/pose_integrity.md). Over a longer interval than 2 T (a gap
# in the fixes) the mean rate says nothing of the turns inside: the whole slip angle.
TURNING = 0.01


def chi2_3_limit(alpha: float) -> float:
    """X with P(chi-square, 3 dof, > x) = alpha (bisection of its closed-form tail)."""
    def tail(x: float) -> float:
        return math.erfc(math.sqrt(0.5 * x)) + math.sqrt(2.0 * x / math.pi) * math.exp(-0.5 * x)

    lo, hi = 0.0, 200.0
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if tail(mid) > alpha else (lo, mid)
    return 0.5 * (lo + hi)


def cusum_limit(slack: float, run: float) -> float:
    """H whose one-sided CUSUM of N(0, 1) with slack k alarms once in `run` samples.

    Siegmund's approximation of the average run length, (e^(2 k h') - 2 k h' - 1) / (2 k^2)
    with h' = h + 1.166, solved for h by bisection.
    """
    def length(h: float) -> float:
        b = 2.0 * slack * (h + 1.166)
        return (math.exp(b) - b - 1.0) / (2.0 * slack * slack)

    lo, hi = 0.0, 100.0
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if length(mid) > run else (mid, hi)
    return 0.5 * (lo + hi)


WINDOW_LIMIT = chi2_3_limit(FALSE_ALARM)
CUSUM_LIMIT = cusum_limit(CUSUM_SLACK, CUSUM_RUN)


@dataclass(frozen=True)
class PoseCheckConfig:
    """The noise and slip model of the check (names as the node's parameters)."""

    sigma_xy: float          # [m] of a fix per position axis (pose_noise.sigma_xy)
    sigma_theta: float       # [rad] of a fix's heading (pose_noise.sigma_theta)
    stamp_jitter: float      # [s] sigma of a fix's stamp against the wheels' stamps
    wheel_slip: float        # [m/m, rad/m] sigma of the odometry per metre rolled
    heading_slip: float      # [rad/rad] sigma of the odometry's heading per radian turned
    slip_angle: float        # [rad] the largest slip angle at O_b while turning
    recovery_time: float     # [s] of agreeing fixes before the check trusts them again
    period: float            # [s] T, the expected fix interval
    wheelbase: float         # [m] l: the turn rate is v sin(delta) / l, (18)

    @classmethod
    def from_params(cls, params: Mapping[str, Any]) -> PoseCheckConfig:
        """From flat parameters, as `core.parameters.CONTROLLER` gives them."""
        return cls(sigma_xy=float(params['pose_noise.sigma_xy']),
                   sigma_theta=float(params['pose_noise.sigma_theta']),
                   **{name: float(params[f'pose_check.{name}']) for name in
                      ('stamp_jitter', 'wheel_slip', 'heading_slip', 'slip_angle',
                       'recovery_time')},
                   period=float(params['period']),
                   wheelbase=float(params['truck.wheelbase']))


class _Pending(NamedTuple):
    """A fix not fused yet, with its prediction from the estimate before it."""

    fix: Pose2D
    stamp_ns: int
    odometry: OdometrySample
    predicted: Pose2D
    cov: Cov               # of the prediction
    noise: Cov             # of the fix (its noise and timing)


class PoseCheck:
    """Call `check` with every fix and the odometry at its stamp; `fault` says what is wrong."""

    def __init__(self, config: PoseCheckConfig) -> None:
        self.config = config
        self.fault = ''
        self.trusted = True               # the first fix is taken: nothing to compare with
        self.disagreement = 0.0           # [m] of the last fix from its prediction
        self.statistic = 0.0              # the largest window statistic of the last fix
        self.estimate: Pose2D | None = None   # at the last fused (or carried) fix
        self._cov: Cov = (0.0,) * 6
        self._odometry: OdometrySample | None = None
        self._pending: deque[_Pending] = deque()
        self._cusum = [0.0] * 6           # (+, -) along, across, heading
        self._previous: tuple[Pose2D, int, OdometrySample | None] | None = None
        self._intervals: deque[float] = deque(maxlen=RATE_WINDOW)
        self._agreeing_since: int | None = None
        self._suspect: tuple[float, float, float] | None = None   # the offset that failed
        self._failed: tuple[float, float, float] | None = None    # that of this fix's test
        self._recovery = [0.0] * 10      # innovation sum (3), noise sum (6), count

    @property
    def drift(self) -> float:
        """The largest of the CUSUMs, in sigmas: a fault past CUSUM_LIMIT."""
        return max(self._cusum)

    @property
    def sigma(self) -> tuple[float, float, float]:
        """The newest fix's predicted sigma along and across the truck [m] and in heading [rad].

        Its prediction's and its own (noise and timing): what a single fix is judged against.
        """
        if not self._pending:
            return (math.nan, math.nan, math.nan)
        item = self._pending[-1]
        total = add(item.cov, item.noise)
        var_along, var_across = along_across(total, item.predicted.theta)
        return math.sqrt(var_along), math.sqrt(var_across), math.sqrt(total[5])

    def distrust(self) -> None:
        """Something else went wrong (a stale pose or feedback): re-earn trust from the estimate.

        The gap is no fix interval and the fix before it no reference for a repeat.
        """
        self.trusted, self._agreeing_since, self._previous = False, None, None
        self._intervals.clear()

    def accept(self) -> None:
        """Take the next fix as the truth, whatever the estimate says (re-localisation)."""
        self.estimate, self.fault, self.trusted, self._agreeing_since = None, '', True, None
        self._pending.clear()
        self._suspect = None

    def check(self, fix: Pose2D, stamp_ns: int, odometry: OdometrySample | None) -> bool:
        """One fix; True when it may drive the truck (no fault, and trusted)."""
        fault = self._timing(stamp_ns) or self._frozen(fix, odometry) or self._inconsistent(
            fix, stamp_ns, odometry)
        self._previous = (fix, stamp_ns, odometry)
        if fault:
            self.fault, self.trusted, self._agreeing_since = fault, False, None
            if self._failed is not None:
                self._suspect, self._failed = self._failed, None
            self._pending.clear()          # judged against an estimate they failed
            self._cusum = [0.0] * 6
            return False
        if not self.trusted:
            if self._agreeing_since is None:
                self._agreeing_since = stamp_ns
                self._recovery = [0.0] * 10
            self._add_to_recovery()
            if ((stamp_ns - self._agreeing_since) * 1e-9 < self.config.recovery_time
                    or not self._suspect_ruled_out()):
                return False
            self.trusted, self._suspect = True, None
        self.fault = ''
        return True

    def _add_to_recovery(self) -> None:
        """The newest fix's innovation and noise, for `_suspect_ruled_out`."""
        if not self._pending:
            return
        item, r = self._pending[-1], self._recovery
        for k, v in enumerate(_innovation(item)):
            r[k] += v
        for k, v in enumerate(item.noise):
            r[3 + k] += v
        r[9] += 1.0

    def _suspect_ruled_out(self) -> bool:
        """Whether the fixes since the fault are off the offset that failed by the window limit."""
        if self._suspect is None:
            return True
        r, n = self._recovery, self._recovery[9]
        if n == 0.0 or not self._pending:
            return False
        sx, sy, st = self._suspect
        mean = (r[0] / n - sx, r[1] / n - sy, r[2] / n - st)
        m = n * n
        cov = add(self._pending[-1].cov, (r[3] / m, r[4] / m, r[5] / m, r[6] / m, r[7] / m,
                                          r[8] / m))
        return mahalanobis(mean, cov) > WINDOW_LIMIT

    # --- timing and repeats -----------------------------------------------------------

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

    # --- the filter and its tests -----------------------------------------------------

    def _inconsistent(self, fix: Pose2D, stamp_ns: int, odometry: OdometrySample | None) -> str:
        """Predict the fix, test the newest windows, fuse the fix leaving the queue."""
        noise = self._fix_noise(fix, odometry)
        if self.estimate is None or odometry is None or self._odometry is None:
            # Nothing to compare with (the first fix, a re-localisation, no wheels yet).
            self.estimate, self._cov, self._odometry = fix, noise, odometry
            self._pending.clear()
            self.disagreement = self.statistic = 0.0
            return ''
        base, base_cov, base_odometry = ((self._pending[-1].predicted, self._pending[-1].cov,
                                          self._pending[-1].odometry) if self._pending
                                         else (self.estimate, self._cov, self._odometry))
        predicted, cov = self._predict(base, base_cov, base_odometry, odometry)
        self._pending.append(_Pending(fix, stamp_ns, odometry, predicted, cov, noise))
        self.disagreement = math.hypot(fix.x - predicted.x, fix.y - predicted.y)
        fault = self._window_test()
        if fault:
            return fault
        if len(self._pending) > LAG:
            return self._release(self._pending.popleft())
        return ''

    def _predict(self, pose: Pose2D, cov: Cov, before: OdometrySample,
                 after: OdometrySample) -> tuple[Pose2D, Cov]:
        """`pose` moved by the odometry from `before` to `after`, and its covariance."""
        cfg = self.config
        motion = relative(before.pose, after.pose)         # in O_b's frame at `before`
        ds = math.copysign(after.distance - before.distance, motion.x)
        d_theta = motion.theta
        dt = max((after.stamp_ns - before.stamp_ns) * 1e-9, 1e-3)
        # The slip angle: O_b moves off its heading to the side opposite the turn's sign.
        turning = 1.0 if dt > 2.0 * cfg.period else min(1.0, abs(d_theta) / (TURNING * dt))
        half = 0.5 * cfg.slip_angle * turning
        lateral = -math.copysign(half, d_theta) * ds if d_theta else 0.0
        moved = compose(pose, Pose2D(motion.x, motion.y + lateral, d_theta))
        c, s = math.cos(pose.theta), math.sin(pose.theta)
        dx, dy = moved.x - pose.x, moved.y - pose.y
        xx, xy, xt, yy, yt, tt = cov
        # The heading's uncertainty swings the displacement (F P F^T, F = d moved / d pose).
        xx, xy, yy = xx - 2 * dy * xt + dy * dy * tt, xy - dy * yt + dx * xt - dx * dy * tt, (
            yy + 2 * dx * yt + dx * dx * tt)
        xt, yt = xt - dy * tt, yt + dx * tt
        # The slip of this move, along and across the truck's heading, then in heading; and
        # the odometry's own spread (a steering angle that moved between its samples), in
        # position either way and in heading over the wheelbase.
        rolled = abs(ds)
        spread = after.spread - before.spread + after.guess + before.guess
        q_along = (cfg.wheel_slip * rolled) ** 2
        q_across = (half * rolled) ** 2
        q_spread = spread * spread
        q_theta = ((cfg.wheel_slip * rolled) ** 2 + (cfg.heading_slip * abs(d_theta)) ** 2
                   + q_spread / (cfg.wheelbase * cfg.wheelbase))
        return moved, (xx + q_along * c * c + q_across * s * s + q_spread,
                       xy + (q_along - q_across) * c * s, xt,
                       yy + q_along * s * s + q_across * c * c + q_spread, yt, tt + q_theta)

    def _fix_noise(self, fix: Pose2D, odometry: OdometrySample | None) -> Cov:
        """The fix's covariance: its noise, and its stamp's jitter times the speed."""
        cfg = self.config
        var_xy, var_theta = cfg.sigma_xy ** 2, cfg.sigma_theta ** 2
        if odometry is None:
            return (var_xy, 0.0, 0.0, var_xy, 0.0, var_theta)
        speed = odometry.v * math.cos(odometry.delta) * cfg.stamp_jitter    # O_b's, (16)-(17)
        rate = odometry.v * math.sin(odometry.delta) / cfg.wheelbase * cfg.stamp_jitter
        c, s = math.cos(fix.theta), math.sin(fix.theta)
        jitter = speed * speed
        return (var_xy + jitter * c * c, jitter * c * s, 0.0, var_xy + jitter * s * s, 0.0,
                var_theta + rate * rate)

    def _window_test(self) -> str:
        """The mean innovation of the newest 1, 2 and LAG fixes against the model."""
        newest = self._pending[-1]
        worst, worst_n, worst_mean = 0.0, 0, (0.0, 0.0, 0.0)
        sx = sy = st = 0.0
        rxx = rxy = ryy = rtt = 0.0           # the fixes' noise: no xt, yt terms
        cxx, cxy, cxt, cyy, cyt, ctt = newest.cov
        for n, item in enumerate(reversed(self._pending), start=1):
            ix, iy, it = _innovation(item)
            sx, sy, st = sx + ix, sy + iy, st + it
            nxx, nxy, _, nyy, _, ntt = item.noise
            rxx, rxy, ryy, rtt = rxx + nxx, rxy + nxy, ryy + nyy, rtt + ntt
            if n not in WINDOWS:
                continue
            mean = (sx / n, sy / n, st / n)
            # The prediction's error is common to the window (its newest, the largest, is
            # taken); the fixes' own errors average out.
            w = 1.0 / (n * n)
            value = mahalanobis(mean, (cxx + w * rxx, cxy + w * rxy, cxt, cyy + w * ryy, cyt,
                                        ctt + w * rtt))
            if value > worst:
                worst, worst_n, worst_mean = value, n, mean
        self.statistic = worst
        if worst <= WINDOW_LIMIT:
            return ''
        self._failed = worst_mean
        dx, dy, dtheta = worst_mean
        return (f'pose disagrees with the wheels: {math.hypot(dx, dy):.3f} m, '
                f'{abs(dtheta):.4f} rad from where the odometry puts the truck (the mean of '
                f'the last {worst_n} fixes, chi-square {worst:.0f} > {WINDOW_LIMIT:.0f})')

    def _release(self, item: _Pending) -> str:
        """The oldest fix leaves the queue: fused while trusted, else the estimate is carried."""
        if not self.trusted:   # the queue's predictions already start from this one
            self.estimate, self._cov, self._odometry = item.predicted, item.cov, item.odometry
            return ''
        innovation = _innovation(item)
        s = add(item.cov, item.noise)
        fault = self._cusum_test(innovation, s, item.predicted.theta)
        if fault:
            self._failed = innovation
            return fault
        (dx, dy, dtheta), self._cov = kalman_update(item.cov, s, innovation)
        p = item.predicted
        self.estimate = Pose2D(p.x + dx, p.y + dy, p.theta + dtheta)
        self._odometry = item.odometry
        self._rebase()
        return ''

    def _rebase(self) -> None:
        """Predict the fixes still queued again, from the estimate just updated."""
        base, cov, odometry = self.estimate, self._cov, self._odometry
        assert base is not None and odometry is not None
        for i, item in enumerate(self._pending):
            base, cov = self._predict(base, cov, odometry, item.odometry)
            self._pending[i] = item._replace(predicted=base, cov=cov)
            odometry = item.odometry

    def _cusum_test(self, innovation: tuple[float, float, float], s: Cov,
                    heading: float) -> str:
        """Each fused innovation, in sigmas along and across the truck and in heading."""
        c, si = math.cos(heading), math.sin(heading)
        along = c * innovation[0] + si * innovation[1]
        across = -si * innovation[0] + c * innovation[1]
        var_along, var_across = along_across(s, heading)
        names = ('along the truck', 'across the truck', 'in heading')
        for axis, (value, var) in enumerate(((along, var_along), (across, var_across),
                                             (innovation[2], s[5]))):
            z = value / math.sqrt(var)
            up, down = 2 * axis, 2 * axis + 1
            self._cusum[up] = max(0.0, self._cusum[up] + z - CUSUM_SLACK)
            self._cusum[down] = max(0.0, self._cusum[down] - z - CUSUM_SLACK)
            total = max(self._cusum[up], self._cusum[down])
            if total > CUSUM_LIMIT:
                return (f'pose drifts from the wheels {names[axis]}: the fixes add up to '
                        f'more than slip and noise explain (CUSUM {total:.1f} > '
                        f'{CUSUM_LIMIT:.1f}; this fix {z:+.1f} sigma)')
        return ''


def _innovation(item: _Pending) -> tuple[float, float, float]:
    """The fix minus its prediction, in `map` (the heading wrapped)."""
    return (item.fix.x - item.predicted.x, item.fix.y - item.predicted.y,
            wrap_angle(item.fix.theta - item.predicted.theta))
