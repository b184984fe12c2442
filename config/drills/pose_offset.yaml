# The NAV200 reports 1 m further along x from 4 s on, to the end (no duration): the truck
# must stop and never report the goal reached.
faults:
  - {kind: pose_offset, at: 4.0, dx: 1.0, dy: 0.0, dtheta: 0.0}
