"""The `plc_bridge` node's parameters (`forklift_nav.params.schema`).

The PLC emulator reads the same limits and encoder scaling, so that both ends of the link
agree (docs/plc-protocol.md). The truck's values are the shared ones of `core.parameters`;
the limits, the rates, the timeouts and the commander are read-only, as there.
"""
from __future__ import annotations

from forklift_nav.core.parameters import (
    A_MAX,
    DELTA_MAX,
    FAULT_DECELERATION,
    JOINTS,
    V_MAX,
    WHEEL_RADIUS,
)
from forklift_nav.params.schema import Param, Schema

PLC_BRIDGE = Schema('plc_bridge', (
    Param('port', '/dev/ttyS0', 'serial device of the PLC link', read_only=True),
    Param('baudrate', 115200, 'serial speed, 8N1; must match the PLC', 'bit/s', 1200, 921600,
          read_only=True),
    Param('send_rate', 20.0, 'fixed command-frame rate (at 20 Hz two frames in a row may be '
          'lost before the 200 ms PLC watchdog trips)', 'Hz', 15.0, 100.0, read_only=True),
    Param('command_timeout', 0.3, 'drive_command older than this: zero speed, steering held',
          's', 0.05, 1.0, read_only=True),
    Param('feedback_timeout', 0.2, 'no PLC feedback for this long: link reported down', 's',
          0.05, 1.0, read_only=True),
    Param('commander', 'configuration_controller', 'the only node drive_command is taken '
          'from (a name in the bridge namespace); any other publisher stops the truck',
          read_only=True),
    V_MAX,
    A_MAX,
    FAULT_DECELERATION,
    DELTA_MAX,
    WHEEL_RADIUS,
    *JOINTS,
    Param('encoder.drive_counts_per_rev', 102400.0, 'drive encoder counts per wheel '
          'revolution', '', 1.0, 1e9),
    Param('encoder.steer_counts_per_rad', 10430.378, 'steering encoder counts per radian', '',
          1.0, 1e9),
    Param('diagnostic_updater.period', 1.0, '/diagnostics period', 's', 0.05, 10.0,
          read_only=True),
))
