"""The `nav200_driver` node's parameters (`forklift_nav.params.schema`).

The line settings are the NAV200's (19200 8E1, docs/nav200-protocol.md section 1); the
speed input's joint names and the truck geometry are the shared ones of `core.parameters`.
"""
from __future__ import annotations

import math

from forklift_nav.core.parameters import JOINTS, TRUCK, V_MAX
from forklift_nav.nav200.codec import OMEGA_COUNTS_PER_RAD_S
from forklift_nav.params.schema import Param, Schema

NAV200_DRIVER = Schema('nav200_driver', (
    Param('port', '/dev/nav200', 'serial device of the NAV200 (best a udev symlink)',
          read_only=True),
    Param('baudrate', 19200, 'baud rate (the NAV200 talks 19200 8E1)', 'bit/s', 1200, 230400,
          read_only=True),
    Param('parity', 'even', 'parity (the NAV200 uses even)', choices=('none', 'even', 'odd'),
          read_only=True),
    Param('frame_id', 'map', 'header.frame_id of the pose (the reflector layer frame)'),
    Param('rate', 10.0, 'position requests per second', 'Hz', 0.5, 25.0),
    Param('timeout', 0.5, 'how long to wait for each position reply', 's', 0.05, 10.0),
    Param('setup_timeout', 5.0, 'how long to wait for a setup reply (SA, PA/PN, PL, SV, ST): '
          'mode changes are slow; Player waits 5 s, the Java driver 10 s', 's', 0.5, 30.0),
    Param('failures_before_reinit', 3, 'failed position requests in a row before the '
          'positioning setup is run again (before that each one is retried)', '', 1, 20),
    Param('scan_period', 0.125, 'scan-head revolution: at most one new fix per period '
          '(8 Hz); the rate diagnostic expects min(rate, 1/scan_period)', 's', 0.05, 1.0,
          read_only=True),
    Param('min_quality', 50, 'fixes with a lower quality (0..100) are not published', '', 0,
          100),
    *(Param(f'fix_area.{name}', default, f'a fix of O_b with {name[0]} {side} is refused '
            '(implausible)', 'm', -1e4, 1e4, read_only=True)
      for name, default, side in (('x_min', -100.0, 'below'), ('x_max', 100.0, 'above'),
                                  ('y_min', -100.0, 'below'), ('y_max', 100.0, 'above'))),
    Param('jump_margin', 0.2, 'a fix further than limits.v_max * dt + this from the last '
          'published one is refused (implausible)', 'm', 0.02, 2.0, read_only=True),
    Param('heading_margin', 0.1, 'the same in heading, with limits.v_max / truck.wheelbase '
          'as the turn rate', 'rad', 0.01, 1.0, read_only=True),
    Param('stddev_xy', 0.01 / math.sqrt(3.0), 'standard deviation of x and y of a fix of '
          'quality 100 (Section 5.1: +-1 cm uniform); x 100/quality', 'm', 1e-4, 1.0),
    Param('stddev_yaw', 0.001 / math.sqrt(3.0), 'the same for the heading (+-1 mrad '
          'uniform)', 'rad', 1e-5, 0.5),
    Param('layer', 0, 'reflector layer to position in (PL)', '', 0, 254),
    Param('sliding_mean', 0, '0 enters positioning with PA; n > 0 with PN n '
          '(device-side averaging over n fixes)', '', 0, 255),
    Param('mount_x', 0.0, 'scanner head x from O_b in the truck frame (forward)', 'm', -20.0,
          20.0),
    Param('mount_y', 0.0, 'scanner head y from O_b in the truck frame (left)', 'm', -20.0,
          20.0),
    Param('mount_yaw', 0.0, 'scanner head yaw relative to the truck x axis (CCW)', 'rad',
          -math.pi, math.pi),
    Param('use_speed_input', False, 'give the device the measured speed from drive_feedback',
          read_only=True),
    Param('speed_telegram', 'Pw', 'Pw (scanner frame + turn rate), PV (layer frame + turn '
          'rate) or Pv (scanner frame, no turn rate)', choices=('Pv', 'Pw', 'PV')),
    Param('feedback_timeout', 0.5, 'older drive_feedback is ignored (the driver sends PP '
          'then)', 's', 0.01,
          10.0),
    Param('omega_scale', OMEGA_COUNTS_PER_RAD_S, 'turn-rate counts per rad/s in Pw/PV '
          '(uncertain; 32768/pi per the drivers)', '', 1.0, 100000.0),
    *TRUCK,
    V_MAX,
    *JOINTS,
))
