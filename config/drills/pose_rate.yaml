# nav200_driver's `rate` raised from 10 Hz to 25 Hz (the top of its range) for 3 s; the
# figures give the rate that really arrived over the 19200-baud link.
faults:
  - {kind: pose_rate, at: 4.0, hz: 25.0, duration: 3.0}
