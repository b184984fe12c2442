# The PLC's serial cable pulled for 2 s: the PLC's watchdog brakes the wheel.
faults:
  - {kind: plc_unplug, at: 4.0, duration: 2.0}
