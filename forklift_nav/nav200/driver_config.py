"""`DriverConfig`: what `Nav200Session` needs from the `nav200_driver` parameters; no ROS."""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
import math
from typing import Any

from forklift_nav import nav200
from forklift_nav.core.geometry import Pose2D
from forklift_nav.nav200.fix_checks import FixLimits

NO_MOUNT = Pose2D(0.0, 0.0, 0.0)
DEFAULT_LIMITS = FixLimits()


@dataclass(frozen=True)
class DriverConfig:
    """What the session needs from the parameters; replaced as a whole when one changes."""

    rate: float = 10.0
    timeout: float = 0.5
    setup_timeout: float = 5.0
    failures_before_reinit: int = 3
    limits: FixLimits = DEFAULT_LIMITS
    stddev_xy: float = 0.01 / math.sqrt(3.0)
    stddev_yaw: float = 0.001 / math.sqrt(3.0)
    min_quality: int = 50
    layer: int = 0
    sliding_mean: int = 0
    mount: Pose2D = NO_MOUNT
    use_speed_input: bool = False
    speed_telegram: str = 'Pw'
    omega_scale: float = nav200.OMEGA_COUNTS_PER_RAD_S
    feedback_timeout: float = 0.5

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
