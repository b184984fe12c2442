# Every kind but the persistent offset in one run, spaced so that each stop and recovery is
# over, and the truck back at speed, before the next fault:
#   bringup --start -40 0 0 --goal 0 0 0 --timeout 120 --drill config/drills/all.yaml
# The files beside it hold one kind each, for a start 9 m from the goal.
faults:
  - {kind: pose_freeze, at: 4.0, duration: 2.0}
  - {kind: nav200_unplug, at: 11.0, duration: 2.0}
  - {kind: pose_rate, at: 18.0, hz: 25.0, duration: 3.0}
  - {kind: plc_unplug, at: 26.0, duration: 2.0}
  - {kind: kill, node: plc_bridge, at: 33.0, restart_after: 2.0}
  - {kind: pause, node: configuration_controller, at: 44.0, duration: 2.0}
