# A stranger's participant (as rviz2 or `ros2 bag record -a` would be) joins the graph every
# 2 s with a reader on every topic, and leaves again, for 20 s while the truck drives: nothing
# may stall, no fault, and the goal is reached.
#   bringup --start -30 0 0 --goal 0 0 0 --drill config/drills/join.yaml
faults:
  - {kind: join, at: 2.0, duration: 20.0, period: 2.0}
