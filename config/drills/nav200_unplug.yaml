# The NAV200's serial cable pulled for 2 s.
faults:
  - {kind: nav200_unplug, at: 4.0, duration: 2.0}
