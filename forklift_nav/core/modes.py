"""The modes of `core.controller.ConfigurationController`, as the status topic shows them."""
from __future__ import annotations

import enum


class Mode(enum.Enum):
    """What the controller is doing; the values are what the status topic shows."""

    IDLE = 'idle'
    STARTING = 'starting'       # a goal arrived; the direction is chosen at the next pose
    FORWARD = 'forward'
    BACKWARD = 'backward'
    ESCAPING = 'escaping'
    HOLDING = 'holding'
    ALIGNING = 'aligning'
    APPROACHING = 'approaching'
    REPOSITIONING = 'repositioning'   # a leg along the axis, from where the turns are short
    ENTERING = 'entering'       # the pallet entry: straight along the goal's axis
    TURNING = 'turning in place'
    SETTLING = 'settling'
    REACHED = 'reached'
    STOPPED = 'stopped by fault'


DRIVING = (Mode.FORWARD, Mode.BACKWARD)
INACTIVE = (Mode.IDLE, Mode.REACHED)     # the controller's; STOPPED is the supervisor's
