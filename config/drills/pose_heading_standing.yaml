# The NAV200's heading jumps 0.03 rad (fifty times its noise's sigma) the first time the truck
# stands in its final approach, to the end. The truck must stay stopped, never `reached`.
#   bringup --start -9 0 0 --goal 0 0 0 --drill config/drills/pose_heading_standing.yaml
faults:
  - {kind: pose_offset, at: standing, dx: 0.0, dy: 0.0, dtheta: 0.03}
