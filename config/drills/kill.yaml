# plc_bridge killed (SIGKILL) and started again with the same command line 2 s later.
faults:
  - {kind: kill, node: plc_bridge, at: 4.0, restart_after: 2.0}
