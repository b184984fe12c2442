"""The configuration controller's parameters, and the truck's that every node shares.

`TRUCK`, `LIMITS` and `JOINTS` are the `/**` values of `config/forklift_nav.yaml`: each node
that needs one declares it from here, so all nodes agree. `CONTROLLER` is the schema of the
`configuration_controller` node (`forklift_nav.params.schema`); its values build
`ControllerConfig` and `SupervisorConfig`.

Safety values (the truck's geometry and limits, the pose checks, the workspace) are read-only:
they change only with a restart on a params file, never over the parameter service, and their
ranges are what a 1.5 t truck can physically do, so that no value switches a check off.
"""
from __future__ import annotations

from forklift_nav.params.schema import Param, Schema

WHEELBASE = Param('truck.wheelbase', 1.3, 'l, O_b (front axle midpoint) to the drive wheel',
                  'm', 0.3, 4.0, read_only=True)
WHEEL_RADIUS = Param('truck.wheel_radius', 0.15, 'r_r of the drive wheel: v = omega r_r', 'm',
                     0.05, 0.6, read_only=True)
TRUCK = (WHEELBASE, WHEEL_RADIUS)

V_MAX = Param('limits.v_max', 1.5, '|v| limit of the drive wheel', 'm/s', 0.05, 3.0,
              read_only=True)
A_MAX = Param('limits.a_max', 1.0, '|dv/dt| limit', 'm/s^2', 0.05, 2.0, read_only=True)
FAULT_DECELERATION = Param(
    'limits.fault_deceleration', 1.5, 'deceleration of a fault stop (category 1, ISO 3691-4)',
    'm/s^2', 0.5, 2.0, read_only=True)
DELTA_MAX = Param('limits.delta_max', 1.5708, '|delta| limit', 'rad', 0.1, 1.5718,
                  read_only=True)
LIMITS = (
    V_MAX,
    A_MAX,
    FAULT_DECELERATION,
    DELTA_MAX,
    Param('limits.delta_rate_max', 1.5, '|d delta/dt| limit', 'rad/s', 0.05, 3.0,
          read_only=True),
    Param('limits.steering_error_max', 0.35, 'no wheel speed while the wheel is this far off',
          'rad', 0.05, 1.5708, read_only=True),
    Param('limits.turn_rate_max', 0.6, '|dtheta/dt| when turning in place', 'rad/s', 0.05,
          1.5, read_only=True),
)

JOINTS = (
    Param('traction_joint', 'traction_joint', 'JointState name of the drive wheel'),
    Param('steering_joint', 'steering_joint', 'JointState name of the steering axis'),
)

CONTROLLER = Schema('configuration_controller', (
    Param('law', 'robust', 'robust (79)-(85) or nominal (51)-(55)',
          choices=('robust', 'nominal')),
    Param('period', 0.125, 'T, the NAV200 fix period (8 Hz scan head) the gain condition is '
          'checked against', 's', 0.01, 1.0),
    Param('k_v1', 0.9, 'k_v1 of (44)', '1/s', 0.0, 10.0),
    Param('k_v2', 5.0, 'k_v2 of (45); 2 k_v1 < k_v2 < 1/T', '1/s', 0.0, 100.0),
    Param('k_v3', 0.2, 'bound of the robust term (74)-(75)', 'm/s', 0.0, 2.0),
    Param('epsilon', 0.005, 'boundary layer of (74)-(75)', '1/s', 0.0, 1.0),
    Param('k_bar', 0.1, 'bound of the modelling errors; 2 k_bar < 2 k_v1', '', 0.0, 10.0),
    Param('k_theta', 4.5, 'heading gain when turning in place; k_theta T < 1', '1/s', 0.0,
          100.0),
    Param('phi_max', 0.9, "|phi| saturation in alpha'", '', 0.0, 1e9),
    Param('xy_tolerance', 0.02, 'goal reached: position', 'm', 0.0, 1.0),
    Param('yaw_tolerance', 0.01, 'goal reached: heading', 'rad', 0.0, 1.0),
    Param('settle_time', 0.5, 'the truck stands this long before reached', 's', 0.0,
          10.0),
    Param('final_radius', 0.3, 'below it the laws give way to the final approach; 0: laws only',
          'm', 0.0, 10.0),
    Param('hold_samples', 2, 'fixes at least, standing, before each final-approach decision',
          '', 1, 100),
    Param('max_hold_time', 30.0, 'longest stand for one decision; a tolerance that needs longer '
          'at the pose noise is refused', 's', 1.0, 120.0),
    Param('pose_noise.sigma_xy', 0.0058, 'sigma of a NAV200 fix per position axis (uniform '
          'within 0.01 m: 0.01 / sqrt(3))', 'm', 1e-4, 0.1),
    Param('pose_noise.sigma_theta', 0.00058, 'sigma of a NAV200 fix in heading', 'rad', 1e-5,
          0.1),
    Param('entry_length', 0.0, "pallet entry: the truck docks this far behind the goal on its "
          'axis, then drives the forks in straight; 0: none', 'm', 0.0, 5.0),
    Param('approach_speed', 1.0, 'speed of the final approach', 'm/s', 0.0, 2.0),
    Param('direction_hysteresis', 0.2, '|alpha| past pi/2 before the direction flips', 'rad',
          0.0, 1.5),
    Param('direction_confirm', 3, 'samples past the hysteresis before the direction flips', '',
          1, 100),
    Param('escape_speed', 0.1, 'v_epsilon of Remark 2', 'm/s', 0.0, 1.0),
    Param('escape_time', 1.0, 't_epsilon of Remark 2', 's', 0.0, 10.0),
    Param('progress_timeout', 15.0, 'without rho falling 10 %, fall back to turn-drive-turn',
          's', 0.0, 600.0),
    Param('frame_id', 'map', 'frame of poses and goals; goals in other frames are refused',
          read_only=True),
    Param('goal_senders', '', 'comma-separated node names that may publish goal_pose (a goal '
          'is refused while another node does); empty: anyone, as for rviz2', read_only=True),
    Param('pose_timeout', 0.3, 'no pose for this long: stop and report a fault', 's', 0.05,
          1.0, read_only=True),
    Param('feedback_timeout', 0.25, 'no drive_feedback for this long with a goal: stop, fault',
          's', 0.05, 1.0, read_only=True),
    Param('pose_check.stamp_jitter', 0.01, 'sigma of a fix stamp against the wheels: the fix '
          'is off by the speed times it', 's', 0.001, 0.1, read_only=True),
    Param('pose_check.wheel_slip', 0.01, 'sigma of the wheel odometry per metre rolled, along '
          'the truck and in heading (the pose check and the docking estimate)', '1/m', 0.002,
          0.1, read_only=True),
    Param('pose_check.heading_slip', 0.01, 'sigma of the odometry heading per radian turned '
          '(both alike)', '', 0.002, 0.1, read_only=True),
    Param('pose_check.slip_angle', 0.15, 'largest slip angle at O_b while turning (Section 5.1: '
          '0.1)', 'rad', 0.02, 0.35, read_only=True),
    Param('pose_check.recovery_time', 1.0, 'after a fault, fixes agree this long before the '
          'truck moves', 's', 0.2, 10.0, read_only=True),
    *(Param(f'workspace.{name}', default, f'goals with {name[0]} {side} are refused', 'm',
            -1e4, 1e4, read_only=True)
      for name, default, side in (('x_min', -50.0, 'below'), ('x_max', 50.0, 'above'),
                                  ('y_min', -50.0, 'below'), ('y_max', 50.0, 'above'))),
    *TRUCK,
    *LIMITS,
    *JOINTS,
))
