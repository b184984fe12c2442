"""Wheel odometry: O_b dead-reckoned from the drive wheel's encoder and the steering angle.

`WheelOdometry` integrates the kinematics (16)-(18) over the measured motion of the rear
wheel: the wheel turns by d_phi between two `drive_feedback` samples, so it rolls
ds_w = r_r d_phi, O_b moves ds_w cos(delta) along the heading and the heading turns by
-ds_w sin(delta) / l (the steering angle taken as the mean of the two samples). It integrates
the encoder's running angle rather than the speed, so a gap in the feedback (a restarted bridge,
an unplugged cable) still counts every metre the wheel rolled: the PLC's count runs on. The
pose is in the `odom` frame of REP-105 (its origin where the odometry started), child
`base_link` = O_b.

It keeps a short history, so that `at` gives the odometry at the stamp of a NAV200 fix (the
feedback and the fixes come at their own rates): `core.pose_check` compares each fix with it.
Plain Python, no ROS.
"""
from __future__ import annotations

from collections import deque
import math
from typing import NamedTuple

from forklift_nav.core.drive_joints import DriveState
from forklift_nav.core.geometry import Pose2D

HISTORY = 2.0        # [s] of samples kept for `at`
# [s] a stamp this far past the last sample is extrapolated at its speed; one this far before
# the first sample is from before the wheels began (`began_after`)
EXTRAPOLATE = 0.2
# [s] between two samples further apart the path is not known (a paused node read only the
# newest samples): a straight interpolation across a stop at 1.5 m/s^2 is off by a g^2 / 8,
# 7.5 mm at 0.2 s, the fixes' own noise.
INTERPOLATE = 0.2


class OdometrySample(NamedTuple):
    """The odometry at one feedback sample."""

    stamp_ns: int
    pose: Pose2D          # of O_b in `odom`
    distance: float       # [m] path length of O_b since the start (never decreases)
    turned: float         # [rad] sum of |heading changes| since the start
    v: float              # [m/s] measured wheel speed
    delta: float          # [rad] measured steering angle
    # [m] sum of |ds_w| |d delta| / 2 over the samples: the steering angle is taken as the mean
    # of two samples, and how it moved between them is not known, so each roll's direction is
    # off by up to half the change (a swing and a roll between two samples): O_b's position by
    # up to this, its heading by this over the wheelbase (`core.pose_check` allows for it).
    spread: float = 0.0
    # [m] the same for this sample alone, moved on past the newest sample (`WheelOdometry.at`):
    # the steering may swing and the wheel speed up meanwhile. Not summed: the next sample
    # measures what really happened.
    guess: float = 0.0


class WheelOdometry:
    """Feed `update` with every `drive_feedback` sample; read `latest` or `at(stamp)`.

    `steering_rate` [rad/s] and `acceleration` [m/s^2] are how fast the steering and the
    wheel's speed may change (the limits): past the newest sample the wheel may have swung and
    sped up by that much, which an extrapolated sample's `guess` says.
    """

    def __init__(self, wheelbase: float, steering_rate: float = 0.0,
                 acceleration: float = 0.0) -> None:
        self.wheelbase = wheelbase
        self.steering_rate = steering_rate
        self.acceleration = acceleration
        self._history: deque[OdometrySample] = deque()
        self._wheel_angle = 0.0
        self._start_ns: int | None = None     # the first sample's stamp

    @property
    def latest(self) -> OdometrySample | None:
        """The newest sample (None before the first)."""
        return self._history[-1] if self._history else None

    def began_after(self, stamp_ns: int) -> bool:
        """Whether the first sample is stamped after `stamp_ns`, by at most EXTRAPOLATE.

        Such a stamp is from just before the wheels began to measure, not from a gap in their
        data: the feedback and the fixes come by different paths, so the first sample may
        arrive before a fix measured a little earlier, as a fix may arrive before the sample
        after it (EXTRAPOLATE is the skew of the two allowed either way). A stamp further
        before it is older than that skew: a fix delayed that long, or a clock that is off.
        """
        return (self._start_ns is not None
                and 0 < self._start_ns - stamp_ns <= EXTRAPOLATE * 1e9)

    def update(self, state: DriveState, wheel_radius: float, stamp_ns: int) -> OdometrySample:
        """One feedback sample; returns the odometry after it.

        A sample stamped before the last one is taken as a new reading with no time passed
        (the motion still counts: the encoder saw it).
        """
        last = self.latest
        if last is None:
            self._start_ns = stamp_ns
            sample = OdometrySample(stamp_ns, Pose2D(0.0, 0.0, 0.0), 0.0, 0.0, state.v,
                                    state.delta)
        else:
            ds_w = wheel_radius * (state.wheel_angle - self._wheel_angle)
            pose, ds = roll(last.pose, ds_w, 0.5 * (last.delta + state.delta), self.wheelbase)
            spread = 0.5 * abs(ds_w * (state.delta - last.delta))
            sample = OdometrySample(max(stamp_ns, last.stamp_ns), pose, last.distance + ds,
                                    last.turned + abs(pose.theta - last.pose.theta),
                                    state.v, state.delta, last.spread + spread)
        self._wheel_angle = state.wheel_angle
        self._history.append(sample)
        while sample.stamp_ns - self._history[0].stamp_ns > HISTORY * 1e9:
            self._history.popleft()
        return sample

    def at(self, stamp_ns: int) -> OdometrySample | None:
        """The odometry at a stamp: interpolated between samples, extrapolated a little.

        Before the oldest sample kept, the oldest; past the newest, the newest moved on at its
        measured speed for at most `EXTRAPOLATE` seconds (fixes may be stamped a feedback
        period after the last sample that arrived).
        """
        if not self._history:
            return None
        newest = self._history[-1]
        if stamp_ns >= newest.stamp_ns:
            return self._moved_on(newest, stamp_ns)
        if stamp_ns <= self._history[0].stamp_ns:
            return self._history[0]
        before, after = self._bracket(stamp_ns)
        w = (stamp_ns - before.stamp_ns) / (after.stamp_ns - before.stamp_ns)

        def between(a: float, b: float) -> float:
            return a + w * (b - a)

        pose = Pose2D(*(between(a, b) for a, b in zip(before.pose, after.pose, strict=True)))
        return OdometrySample(stamp_ns, pose, between(before.distance, after.distance),
                              between(before.turned, after.turned), after.v, after.delta,
                              between(before.spread, after.spread))

    def measured_at(self, stamp_ns: int) -> OdometrySample | None:
        """`at`, where the samples measured the stamp; None where they did not.

        None before the oldest sample kept, more than EXTRAPOLATE past the newest, or between
        two samples more than INTERPOLATE apart: what the pose check compares a fix with
        (`core.pose_check`) must be what the wheels measured, not a guess.
        """
        if not self._history or stamp_ns < self._history[0].stamp_ns:
            return None
        newest = self._history[-1]
        if stamp_ns >= newest.stamp_ns:
            return (None if (stamp_ns - newest.stamp_ns) * 1e-9 > EXTRAPOLATE
                    else self._moved_on(newest, stamp_ns))
        before, after = self._bracket(stamp_ns)
        if (after.stamp_ns - before.stamp_ns) * 1e-9 > INTERPOLATE:
            return None
        return self.at(stamp_ns)

    def _bracket(self, stamp_ns: int) -> tuple[OdometrySample, OdometrySample]:
        """The samples on either side of a stamp inside the history, searched from the newest."""
        after = self._history[-1]
        for before in reversed(self._history):
            if before.stamp_ns <= stamp_ns:
                break
            after = before
        return before, after

    def known_at(self, stamp_ns: int) -> OdometrySample | None:
        """The odometry at a stamp from the samples up to it only, the last moved on.

        What the controller steers by (`core.dock_phases`): unlike `at`, it does not depend
        on whether a later sample has arrived yet, so the offline replay, which sees the
        messages in the bag's order, computes what the node computed.
        """
        for sample in reversed(self._history):
            if sample.stamp_ns <= stamp_ns:
                return self._moved_on(sample, stamp_ns)
        return self._history[0] if self._history else None

    def _moved_on(self, sample: OdometrySample, stamp_ns: int) -> OdometrySample:
        """`sample` moved on at its measured speed to `stamp_ns`, for at most EXTRAPOLATE."""
        h = min((stamp_ns - sample.stamp_ns) * 1e-9, EXTRAPOLATE)
        pose, ds = roll(sample.pose, sample.v * h, sample.delta, self.wheelbase)
        return OdometrySample(stamp_ns, pose, sample.distance + ds,
                              sample.turned + abs(pose.theta - sample.pose.theta),
                              sample.v, sample.delta, sample.spread,
                              0.5 * (abs(sample.v) * self.steering_rate + self.acceleration)
                              * h * h)


def roll(pose: Pose2D, ds_w: float, delta: float, wheelbase: float) -> tuple[Pose2D, float]:
    """O_b after the drive wheel rolls ds_w [m] at steering delta; and |ds| of O_b."""
    d_theta = -ds_w * math.sin(delta) / wheelbase                                   # (18)
    ds = ds_w * math.cos(delta)
    heading = pose.theta + 0.5 * d_theta
    return Pose2D(pose.x + ds * math.cos(heading),                                  # (16)
                  pose.y + ds * math.sin(heading),                                  # (17)
                  pose.theta + d_theta), abs(ds)
