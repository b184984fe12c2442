"""`ControllerConfig`: the gains, limits and tolerances of `core.controller`, checked."""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
import functools
import math
from typing import Any

from forklift_nav.core.control_laws import Gains
from forklift_nav.core.entry import staging_tolerances
from forklift_nav.core.limits import Limits
from forklift_nav.core.pose_estimate import fixes_needed, supported_tolerance, Z_THETA, Z_XY


@dataclass(frozen=True)
class ControllerConfig:
    """Everything the controller needs besides poses and goals."""

    gains: Gains
    limits: Limits
    wheelbase: float
    robust: bool
    xy_tolerance: float
    yaw_tolerance: float
    settle_time: float
    final_radius: float
    hold_samples: int
    max_hold_time: float
    sigma_xy: float
    sigma_theta: float
    stamp_jitter: float          # [s] sigma of a fix's stamp against the wheels'
    wheel_slip: float            # [m/m, rad/m] sigma of the odometry per metre rolled
    heading_slip: float          # [rad/rad] sigma of the odometry heading per radian turned
    approach_speed: float
    direction_hysteresis: float
    direction_confirm: int
    escape_speed: float
    escape_time: float
    progress_timeout: float
    entry_length: float          # [m] of the pallet entry (`core.entry`); 0: none

    def __post_init__(self) -> None:
        for name in ('wheelbase', 'xy_tolerance', 'yaw_tolerance', 'approach_speed',
                     'escape_speed', 'escape_time', 'progress_timeout'):
            value = getattr(self, name)
            if not (value > 0.0 and math.isfinite(value)):
                raise ValueError(f'{name} must be a positive finite number, got {value}')
        if not (0.0 <= self.final_radius < math.inf and 0.0 <= self.settle_time < math.inf):
            raise ValueError('final_radius and settle_time must be finite and >= 0')
        if 0.0 < self.final_radius <= self.xy_tolerance:
            raise ValueError(f'final_radius {self.final_radius} must be 0 (laws only) or '
                             f'larger than xy_tolerance {self.xy_tolerance}')
        if not 0.0 <= self.direction_hysteresis < 0.5 * math.pi:
            raise ValueError('direction_hysteresis must be in [0, pi/2)')
        if self.direction_confirm < 1 or self.hold_samples < 1:
            raise ValueError('direction_confirm and hold_samples must be >= 1')
        if not self.laws_only:
            self._check_supported('xy_tolerance', self.xy_tolerance, self.sigma_xy, Z_XY, 'm')
            self._check_supported('yaw_tolerance', self.yaw_tolerance, self.sigma_theta,
                                  Z_THETA, 'rad')
        if not 0.0 <= self.entry_length < math.inf:
            raise ValueError(f'entry_length must be finite and >= 0, got {self.entry_length}')
        if self.entry_length > 0.0:
            if self.laws_only:
                raise ValueError('entry_length needs the final approach: final_radius > 0')
            xy, yaw = self.staging_tolerances
            self._check_supported('the staging pose\'s xy tolerance', xy, self.sigma_xy, Z_XY,
                                  'm')
            self._check_supported('the staging pose\'s yaw tolerance', yaw, self.sigma_theta,
                                  Z_THETA, 'rad')

    @property
    def laws_only(self) -> bool:
        """The paper's controller: the laws as printed, all the way (`final_radius` = 0)."""
        return self.final_radius == 0.0

    @functools.cached_property
    def staging_tolerances(self) -> tuple[float, float]:
        """[m], [rad] at the pallet entry's staging pose (`core.entry`); computed once."""
        return staging_tolerances(self.xy_tolerance, self.yaw_tolerance, self.entry_length)

    def _check_supported(self, name: str, tolerance: float, sigma: float, z: float,
                         unit: str) -> None:
        """A tolerance the pose noise cannot support within `max_hold_time` is refused."""
        period = self.gains.period
        needed = fixes_needed(tolerance, sigma, z)
        if needed * period > self.max_hold_time:
            most = max(1, math.floor(self.max_hold_time / period))
            raise ValueError(
                f'{name} {tolerance:g} {unit} needs {needed} standing fixes '
                f'({needed * period:.0f} s) at the pose noise (sigma {sigma:g} {unit}); '
                f'max_hold_time {self.max_hold_time:g} s supports {name} >= '
                f'{supported_tolerance(most, sigma, z):.4f} {unit}')

    @classmethod
    def from_params(cls, params: Mapping[str, Any], **overrides: Any) -> ControllerConfig:
        """Build from flat parameters, as `core.parameters.CONTROLLER` gives them.

        `overrides` with the value None are ignored (unset command-line options).
        """
        p = {**params, **{k: v for k, v in overrides.items() if v is not None}}
        gains = Gains(**{name: float(p[name]) for name in
                         ('k_v1', 'k_v2', 'k_v3', 'epsilon', 'k_bar', 'period', 'k_theta',
                          'phi_max')})
        limits = Limits(**{name: float(p[f'limits.{name}']) for name in
                           ('v_max', 'a_max', 'delta_max', 'delta_rate_max',
                            'steering_error_max', 'turn_rate_max', 'fault_deceleration')})
        if p['law'] not in ('robust', 'nominal'):
            raise ValueError(f"law must be 'robust' or 'nominal', not {p['law']!r}")
        floats = ('xy_tolerance', 'yaw_tolerance', 'settle_time', 'final_radius',
                  'max_hold_time', 'approach_speed', 'direction_hysteresis', 'escape_speed',
                  'escape_time', 'progress_timeout', 'entry_length')
        return cls(gains=gains, limits=limits, wheelbase=float(p['truck.wheelbase']),
                   robust=p['law'] == 'robust',
                   hold_samples=int(p['hold_samples']),
                   sigma_xy=float(p['pose_noise.sigma_xy']),
                   sigma_theta=float(p['pose_noise.sigma_theta']),
                   stamp_jitter=float(p['pose_check.stamp_jitter']),
                   wheel_slip=float(p['pose_check.wheel_slip']),
                   heading_slip=float(p['pose_check.heading_slip']),
                   direction_confirm=int(p['direction_confirm']),
                   **{name: float(p[name]) for name in floats})
