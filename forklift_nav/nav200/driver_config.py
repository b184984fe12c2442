"""`DriverConfig`: what `Nav200Session` needs from the `nav200_driver` parameters; no ROS.

Every value comes from the parameters (`nav200.parameters.NAV200_DRIVER`, the one place with
their defaults): `from_params` for given values, `defaults` for the schema's.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

from forklift_nav.core.geometry import Pose2D
from forklift_nav.nav200.fix_checks import FixLimits
from forklift_nav.nav200.parameters import NAV200_DRIVER


@dataclass(frozen=True)
class DriverConfig:
    """What the session needs from the parameters; replaced as a whole when one changes."""

    rate: float
    timeout: float
    setup_timeout: float
    failures_before_reinit: int
    limits: FixLimits
    stddev_xy: float
    stddev_yaw: float
    min_quality: int
    layer: int
    sliding_mean: int
    mount: Pose2D
    use_speed_input: bool
    speed_telegram: str
    omega_scale: float
    feedback_timeout: float

    @classmethod
    def defaults(cls, **changes: Any) -> DriverConfig:
        """The schema's defaults, with `changes` to the fields."""
        return replace(cls.from_params(NAV200_DRIVER.defaults()), **changes)

    @classmethod
    def from_params(cls, p: Mapping[str, Any]) -> DriverConfig:
        """From the `nav200_driver`'s parameter values (`nav200.parameters`)."""
        limits = FixLimits(
            x_min=p['fix_area.x_min'], x_max=p['fix_area.x_max'], y_min=p['fix_area.y_min'],
            y_max=p['fix_area.y_max'], v_max=p['limits.v_max'],
            yaw_rate_max=p['limits.v_max'] / p['truck.wheelbase'],
            jump_margin=p['jump_margin'], heading_margin=p['heading_margin'],
            scan_period=p['scan_period'])
        return cls(rate=p['rate'], timeout=p['timeout'], setup_timeout=p['setup_timeout'],
                   failures_before_reinit=p['failures_before_reinit'], limits=limits,
                   stddev_xy=p['stddev_xy'], stddev_yaw=p['stddev_yaw'],
                   min_quality=p['min_quality'], layer=p['layer'],
                   sliding_mean=p['sliding_mean'],
                   mount=Pose2D(p['mount_x'], p['mount_y'], p['mount_yaw']),
                   use_speed_input=p['use_speed_input'], speed_telegram=p['speed_telegram'],
                   omega_scale=p['omega_scale'], feedback_timeout=p['feedback_timeout'])

    @property
    def setup(self) -> tuple[int, int]:
        """What the positioning setup gives the device: (layer, sliding_mean)."""
        return self.layer, self.sliding_mean

    @property
    def expected_rate(self) -> float:
        """Fixes per second the device can give at this poll rate: one per scan at most."""
        return min(self.rate, 1.0 / self.limits.scan_period)
