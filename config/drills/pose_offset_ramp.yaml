# The NAV200 drifts 0.5 m along the drive, grown in over 2 s from 4 s on, while the truck
# drives at full speed (about 3 m rolled): far more than any honest slip explains. The truck
# must stop and never report the goal reached.
#   bringup --start -12 0 0 --goal 0 0 0 --drill config/drills/pose_offset_ramp.yaml
faults:
  - {kind: pose_offset, at: 4.0, dx: 0.5, dy: 0.0, dtheta: 0.0, ramp: 2.0}
