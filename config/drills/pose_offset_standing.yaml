# The NAV200 jumps 0.06 m sideways (ten times its noise's sigma) the first time the truck
# stands in its final approach, wheels still, to the end. The truck must stay stopped and
# never report the goal reached.
#   bringup --start -9 0 0 --goal 0 0 0 --drill config/drills/pose_offset_standing.yaml
faults:
  - {kind: pose_offset, at: standing, dx: 0.0, dy: 0.06, dtheta: 0.0}
