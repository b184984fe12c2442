"""The `nav200_driver` node's parameters (`forklift_nav.params.schema`).

The line settings are the NAV200's (19200 8E1, docs/nav200-protocol.md section 1); the
speed input's joint names and the truck geometry are the shared ones of `core.parameters`.
"""
from __future__ import annotations

import math

from forklift_nav.core.parameters import JOINTS, TRUCK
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
    Param('timeout', 0.5, 'how long to wait for each reply', 's', 0.05, 10.0),
    Param('min_quality', 50, 'fixes with a lower quality (0..100) are not published', '', 0,
          100),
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
    *JOINTS,
))
