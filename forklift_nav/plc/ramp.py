"""Speed ramps of the PLC link: the PLC's ramp generator and the PC's re-arm ramp. No ROS.

Two rules, one per end of the link (docs/plc-protocol.md, PLC-15 and PC-9):

- the PLC passes its speed set point through a ramp generator, |dv_sp/dt| <= A_STOP in every
  state, as the drive of a real traction controller does: `core.limits.slew`;
- the PC, on re-arm, ramps the v_d it sends from the measured wheel speed up to the set point
  at `limits.a_max`, but follows at once anything nearer standstill: `ramp_toward`. Its
  controlled stop (a blocked `drive_command`) starts at `stop_start` and slews to zero.

Speeds in m/s, steps in m/s per call (the rate times the time since the last call).
"""
from __future__ import annotations

from forklift_nav.core.limits import slew, toward_zero

A_STOP = 1.5    # [m/s^2] the PLC's ramp (a category-1 stop): equal to limits.fault_deceleration


def ramp_toward(current: float, target: float, max_step: float) -> float:
    """One step of the re-arm ramp from `current` to `target`.

    What slows the wheel down happens at once (`toward_zero`); what speeds it up (away from
    standstill) is limited to `max_step`. A change of direction is a stop, then a ramp.
    """
    slowing = abs(target) < abs(current) or current * target < 0.0
    return slew(toward_zero(current, target) if slowing else current, target, max_step)


def stop_start(sent: float, measured: float) -> float:
    """Where a controlled stop starts: the sent or the measured speed, whichever is slower.

    Ramping down from a sent speed the wheel has not reached would let it accelerate on until
    the falling ramp meets it; ramping from a measured speed above the sent one would ask for
    more than was ever commanded.
    """
    return toward_zero(sent, measured)
