"""The plant simulator's parameters: the run (start, noise, links) and the truck's physics.

`PLANT` holds the physical values of the paper's Section 5.1 (and those it leaves out, with
the reasons in `config/forklift_nav.yaml`); `PlantParams.from_config` reads them with the
shared `truck.*` values. `PLANT_SIMULATOR` is the `plant_simulator` node's schema; its `DRILL`
values (fault drills) are the only ones a run can change.
"""
from __future__ import annotations

from dataclasses import replace

from forklift_nav.core.parameters import JOINTS, TRUCK
from forklift_nav.params.schema import Param, Schema

# The readings of the paper's "random signals with bounds" (`sim.plant.PoseNoise`).
NOISE_MODELS = ('per-sample', 'bias')


def _physical(name: str, default: float, description: str, unit: str = '') -> Param:
    return Param(f'plant.{name}', default, description, unit, 0.0, 1e6)


PLANT = (
    _physical('mass', 1500.0, 'm (Section 5.1)', 'kg'),
    _physical('inertia_body', 350.0, 'I_b about O_b', 'kg m^2'),
    _physical('inertia_steer', 1.2, 'I_delta of the rear wheel about the vertical', 'kg m^2'),
    _physical('inertia_front', 0.1, 'I_f, front wheel about its axle', 'kg m^2'),
    _physical('inertia_rear', 0.6, 'I_r, rear wheel about its axle', 'kg m^2'),
    _physical('front_wheel_radius', 0.025, 'r_f', 'm'),
    _physical('motor_torque_constant', 87.7, 'k_m, both motors', 'N m/A'),
    _physical('motor_resistance', 0.75, 'R_m, both motors', 'ohm'),
    _physical('motor_emf_constant', 0.6, 'k_emf with the gear ratio, both motors', 'V s/rad'),
    _physical('emf_radius', 0.15, 'r_tau of (23), left out by the paper: the wheel radius', 'm'),
    _physical('voltage_max', 48.0, '|u|: battery of a 1.5 t electric truck', 'V'),
    _physical('kp_v', 200.0, 'speed loop P gain (the paper: 400, which rings at 100 Hz)',
              'V s/m'),
    _physical('kd_v', 0.1, 'speed loop D gain (Section 5.1)', 'V s^2/m'),
    _physical('kp_delta', 50.0, 'steering loop P gain (Section 5.1)', 'V/rad'),
    _physical('kd_delta', 1.0, 'steering loop D gain (Section 5.1)', 'V s/rad'),
    _physical('inner_rate', 100.0, 'rate of the PLC loop (Section 2.1)', 'Hz'),
    _physical('steer_stop', 1.6581, 'mechanical stop of the steering, 95 deg', 'rad'),
    _physical('friction_coulomb', 1.2, 'f^c of (92)-(93)', 'N'),
    _physical('friction_stribeck', 1.0, 'Delta f^c of (92)-(93)', 'N'),
    _physical('stribeck_speed', 0.1, 'v_s of (92)', 'm/s'),
    _physical('stribeck_rate', 0.2, 'the Stribeck rate of (93)', 'rad/s'),
    _physical('friction_viscous', 0.5, 'viscous friction of (92)-(93)', 'N s'),
    _physical('slip_angle', 0.1, 'slip angle at O_b, -0.1 sgn(dtheta/dt) (Section 5.1)',
              'rad'),
    _physical('slip_rate_scale', 0.01, 'sgn smoothed as tanh(dtheta/dt / scale)', 'rad/s'),
    _physical('noise_xy', 0.01, 'bound of the uniform position noise', 'm'),
    _physical('noise_theta', 0.001, 'bound of the uniform heading noise', 'rad'),
)


# Switched at run time by `bringup --drill` (hardware mode: they act on the NAV200 emulator).
DRILL = (
    Param('drill.pose_freeze', False, 'hardware: the NAV200 answers with its last fix, bit for '
          'bit'),
    Param('drill.pose_offset_x', 0.0, 'hardware: added to the NAV200 x in the map frame', 'm',
          -100.0, 100.0),
    Param('drill.pose_offset_y', 0.0, 'hardware: added to the NAV200 y in the map frame', 'm',
          -100.0, 100.0),
    Param('drill.pose_offset_theta', 0.0, 'hardware: added to the NAV200 heading', 'rad',
          -3.1416, 3.1416),
    Param('drill.pose_offset_ramp', 0.0, 'hardware: a new offset grows in linearly over this '
          'long (0: a jump)', 's', 0.0, 60.0),
    Param('drill.pose_rate', 0.0, 'hardware: the scan head makes fixes at this rate (0: one '
          'per nav200_scan_period)', 'Hz', 0.0, 100.0),
)

# Every other value is read at start only: the simulated truck is built once.
PLANT_SIMULATOR = Schema('plant_simulator', (*(replace(p, read_only=True) for p in (
    Param('mode', 'hardware', 'hardware: NAV200 and PLC emulators on ptys; direct: topics and '
          '/clock', choices=('hardware', 'direct')),
    Param('start.x', 0.0, 'start pose of O_b', 'm', -1e6, 1e6),
    Param('start.y', 0.0, 'start pose of O_b', 'm', -1e6, 1e6),
    Param('start.theta', 0.0, 'start heading', 'rad', -1e3, 1e3),
    Param('noise', True, 'bounded uniform pose noise of Section 5.1 on the NAV200 readings'),
    Param('noise_model', 'per-sample', 'per-sample: a fresh uniform draw per reading; bias: '
          'one constant offset per run from seed (the reading that reproduces the paper)',
          choices=NOISE_MODELS),
    Param('slip', True, 'slip angle -0.1 sgn(dtheta/dt) at O_b'),
    Param('seed', 0, 'seed of the pose noise', '', 0, 2**31 - 1),
    Param('nav200_link', '/tmp/forklift_nav/nav200', 'stable path of the NAV200 pty (hardware)'),
    Param('plc_link', '/tmp/forklift_nav/plc', 'stable path of the PLC pty (hardware)'),
    Param('mount_x', 0.0, 'NAV200 head x from O_b, as the driver is told', 'm', -20.0, 20.0),
    Param('mount_y', 0.0, 'NAV200 head y from O_b', 'm', -20.0, 20.0),
    Param('mount_yaw', 0.0, 'NAV200 head yaw', 'rad', -3.1416, 3.1416),
    Param('nav200_scan_period', 0.125, 'hardware mode: the emulated scan head makes a new fix '
          'per revolution and answers on its boundary, as the real one (8 Hz)', 's', 0.0, 1.0),
    Param('true_pose_rate', 20.0, 'rate of sim/true_pose and sim/true_odom', 'Hz', 0.1,
          1000.0),
    Param('time_scale', 1.0, 'direct mode: simulated seconds per wall second', '', 0.01, 1000.0),
    Param('pose_rate', 10.0, 'direct mode: rate of pose', 'Hz', 0.1, 100.0),
    Param('command_timeout', 0.3, 'direct mode: drive_command older than this: zero speed', 's',
          0.01, 10.0),
    *TRUCK,
    *JOINTS,
    *PLANT,
)), *DRILL))
