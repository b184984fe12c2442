# Two busy processes, one per core of this machine, for 6 s while the truck drives at full
# speed: the truck drives on or stops under control (no fault but a timing one), and reaches
# the goal once the load is gone.
#   bringup --start -30 0 0 --goal 0 0 0 --drill config/drills/cpu_load.yaml
faults:
  - {kind: cpu_load, at: 5.0, duration: 6.0, processes: 2}
