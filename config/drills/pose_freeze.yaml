# The NAV200 keeps answering its last fix, bit for bit, for 2 s while the truck drives at
# full speed (bringup --start -9 0 0 --goal 0 0 0: 4 s after the goal it is at 1.5 m/s).
faults:
  - {kind: pose_freeze, at: 4.0, duration: 2.0}
