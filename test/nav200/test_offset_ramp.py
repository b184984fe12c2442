"""The drills' NAV200 offset grows in linearly from where it was, on the clock it is given."""
from __future__ import annotations

from manual_clock import ManualClock
import pytest

from forklift_nav.core.geometry import Pose2D
from forklift_nav.nav200.offset_ramp import OffsetRamp


def test_an_offset_without_a_ramp_is_there_at_once() -> None:
    offset = OffsetRamp(clock=ManualClock())
    offset.target = Pose2D(1.0, -0.5, 0.1)
    assert offset.now() == Pose2D(1.0, -0.5, 0.1)


def test_a_ramped_offset_grows_linearly_and_stops_at_its_target() -> None:
    clock = ManualClock()
    offset = OffsetRamp(ramp=2.0, clock=clock)
    offset.target = Pose2D(0.5, 0.0, 0.02)
    assert offset.now() == Pose2D(0.0, 0.0, 0.0)
    clock.advance(0.5)
    assert tuple(offset.now()) == pytest.approx((0.125, 0.0, 0.005))
    clock.advance(10.0)
    assert offset.now() == Pose2D(0.5, 0.0, 0.02)


def test_a_new_target_starts_from_where_the_offset_is() -> None:
    clock = ManualClock()
    offset = OffsetRamp(ramp=1.0, clock=clock)
    offset.target = Pose2D(1.0, 0.0, 0.0)
    clock.advance(0.5)
    offset.ramp, offset.target = 0.0, Pose2D(0.0, 0.0, 0.0)     # the drill undoes it at once
    assert offset.now() == Pose2D(0.0, 0.0, 0.0)
