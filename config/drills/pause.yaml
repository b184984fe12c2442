# configuration_controller stopped (SIGSTOP) for 2 s, then continued (SIGCONT).
faults:
  - {kind: pause, node: configuration_controller, at: 4.0, duration: 2.0}
