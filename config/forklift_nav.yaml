# Parameters of every forklift_nav node, in the ROS 2 params-file format
# (`--ros-args --params-file config/forklift_nav.yaml`). The scenario runner and the tests read
# the same file through forklift_nav.params.params_file, so there is one source of truth.
# SI units and radians throughout. Doubles are written with a decimal point (ROS 2 types them).
# Sections are keyed `/**/<node>` so that they reach the node in any namespace (a plain `<node>`
# key only matches the node in the root namespace).

/**:
  ros__parameters:
    # Truck geometry and the limits every node agrees on.
    truck:
      wheelbase: 1.3          # l [m], O_b (front axle midpoint) to the drive wheel; typical 1.5 t truck
      wheel_radius: 0.15      # r_r [m] (Section 5.1)
    limits:
      v_max: 1.5              # |v| [m/s], drive-wheel speed; indoor AGV speed of a 1.5 t truck
      a_max: 1.0              # |dv/dt| [m/s^2]; keeps a laden truck's load on the forks
      fault_deceleration: 1.5 # [m/s^2] a fault stop (category 1): 1.5 m/s in 1 s, 0.75 m
      delta_max: 1.5708       # |delta| [rad]; pi/2, the wheel turns across for turning in place
      delta_rate_max: 1.5     # |d delta/dt| [rad/s]; a quarter turn in about 1 s
      steering_error_max: 0.35  # [rad] no wheel speed while the wheel is this far off
      turn_rate_max: 0.6      # |dtheta/dt| [rad/s] when turning in place, load on the forks

/**/configuration_controller:
  ros__parameters:
    law: robust               # robust (79)-(85) or nominal (51)-(55)
    period: 0.125             # T [s]: the NAV200 gives a fix per scan (8 Hz), polled at 10 Hz
    k_v1: 0.9                 # [1/s] Section 5.1 has 0.5; 0.9 docks sooner (docs/results.md)
    k_v2: 5.0                 # [1/s]
    k_v3: 0.2                 # [m/s] robust term bound
    epsilon: 0.005            # [1/s] boundary layer of (74)-(75)
    k_bar: 0.1                # bound of the modelling errors, Section 3.2 / 4
    k_theta: 4.5              # [1/s] heading gain when turning in place (Remarks 1, 4)
    phi_max: 0.9              # |phi| saturation inside alpha' (control_laws docstring)
    xy_tolerance: 0.02        # [m] goal reached: position
    yaw_tolerance: 0.01       # [rad] goal reached: heading
    settle_time: 0.5          # [s] the truck stands this long before reached
    final_radius: 0.3         # [m] below it the laws give way to the final approach
    hold_samples: 2           # fixes at least, standing, before each final-approach decision
    max_hold_time: 30.0       # [s] longest stand for one decision (tolerances needing more: refused)
    pose_noise:               # what the final approach averages against (core/pose_estimate.py)
      sigma_xy: 0.0058        # [m] of a fix per axis (uniform within 0.01 m: 0.01 / sqrt(3))
      sigma_theta: 0.00058    # [rad]
    entry_length: 0.0         # [m] pallet entry: staged this far behind the goal (0: none)
    approach_speed: 1.0       # [m/s] final approach (braking to stop on the goal: a_max)
    direction_hysteresis: 0.2 # [rad] |alpha| past pi/2 before the direction flips
    direction_confirm: 3      # samples past the hysteresis before the direction flips
    escape_speed: 0.1         # v_epsilon [m/s] of Remark 2
    escape_time: 1.0          # t_epsilon [s] of Remark 2
    progress_timeout: 15.0    # [s] without rho falling 10 %: fall back to turn-drive-turn
    frame_id: map             # frame of poses and goals (no tf: others are refused)
    goal_senders: ''          # e.g. 'send_goal, rviz2': only these may publish goal_pose; '': anyone
    pose_timeout: 0.3         # [s] no pose for this long: stop, fault
    feedback_timeout: 0.25    # [s] no drive_feedback (25 Hz) for this long with a goal: stop, fault
    pose_check:               # each fix against the wheel odometry (docs/pose_integrity.md)
      stamp_jitter: 0.01      # [s] sigma of a fix stamp: the fix is off by the speed times it
      wheel_slip: 0.01        # [1/m] sigma of the odometry per metre rolled (along, heading)
      heading_slip: 0.01      # sigma of the odometry heading per radian turned
      slip_angle: 0.15        # [rad] largest slip angle at O_b while turning (Section 5.1: 0.1)
      recovery_time: 1.0      # [s] after a fault, fixes agree this long before the truck moves
    workspace:                # goals outside are refused [m]
      x_min: -50.0
      x_max: 50.0
      y_min: -50.0
      y_max: 50.0

/**/nav200_driver:
  ros__parameters:
    port: /dev/nav200         # udev symlink to the NAV200's serial adapter (docs/nav200_driver.md)
    baudrate: 19200           # 8E1, the NAV200's fixed line settings
    parity: even
    frame_id: map             # the reflector layer's frame
    rate: 10.0                # [Hz] position requests, the paper's outer-loop rate
    timeout: 0.5              # [s] per position reply
    setup_timeout: 5.0        # [s] per setup reply (SA, PA/PN, PL): mode changes are slow
    scan_period: 0.125        # [s] one new fix per scan-head revolution: 8 fixes/s at most
    min_quality: 50           # fixes below are not published
    mount_x: 0.0              # [m] scanner head from O_b, forward
    mount_y: 0.0              # [m] left
    mount_yaw: 0.0            # [rad] CCW

/**/forklift_visualizer:
  ros__parameters:
    frame_id: map             # pose, driven_path and markers (rviz/forklift_nav.rviz's fixed frame)
    footprint:                # the outline around O_b; the drive wheel is truck.wheelbase behind it
      front: 0.3              # [m] ahead of O_b (the outline of docs' figures)
      rear_overhang: 0.3      # [m] behind the drive wheel's axis: r_r 0.15 and a 0.15 bumper
      width: 0.9              # [m]
    path:
      max_poses: 2000         # the oldest go: 100 m of path at the spacing below
      min_spacing: 0.05       # [m] a pose joins the path this far from the last one ...
      min_turn: 0.05          # [rad] ... or turned this far (turning in place, Fig. 10)
    tf:                       # only where tf2_ros is installed (README "rviz2")
      odom_tolerance: 0.1     # [s] odom sample used for map -> odom, at most this far from the pose
      transform_tolerance: 0.2  # [s] map -> odom stamped ahead of its pose: past the next fix (0.1-0.125 s)

/**/plant_simulator:
  ros__parameters:
    noise_model: per-sample   # or bias: one constant offset per run, the paper's figures (docs/results.md)
    nav200_scan_period: 0.125 # [s] a new fix per scan-head revolution, as the real NAV200
    plant:
      mass: 1500.0            # m [kg] (Section 5.1)
      inertia_body: 350.0     # I_b [kg m^2] about O_b
      inertia_steer: 1.2      # I_delta [kg m^2] of the rear wheel about the vertical
      inertia_front: 0.1      # I_f [kg m^2] front wheel about its axle
      inertia_rear: 0.6       # I_r [kg m^2] rear wheel about its axle
      front_wheel_radius: 0.025  # r_f [m]
      motor_torque_constant: 87.7  # k_m [N m/A], both motors
      motor_resistance: 0.75  # R_m [ohm], both motors
      motor_emf_constant: 0.6 # k_emf [V s/rad], with the gear ratio, both motors
      emf_radius: 0.15        # r_tau [m] in (23): left out by the paper; the wheel radius
      voltage_max: 48.0       # |u| [V]: battery of a 1.5 t electric truck (not in the paper)
      kp_v: 200.0             # [V s/m]; the paper's 400 rings sampled at 100 Hz (test_plant)
      kd_v: 0.1               # [V s^2/m] (Section 5.1)
      kp_delta: 50.0          # [V/rad] (Section 5.1)
      kd_delta: 1.0           # [V s/rad] (Section 5.1)
      inner_rate: 100.0       # [Hz] the PLC loop (Section 2.1)
      steer_stop: 1.6581      # [rad] mechanical stop of the steering, 95 deg
      friction_coulomb: 1.2   # f^c [N] of (92)-(93)
      friction_stribeck: 1.0  # Delta f^c [N]
      stribeck_speed: 0.1     # v_s [m/s]
      stribeck_rate: 0.2      # [rad/s]
      friction_viscous: 0.5   # [N s]
      slip_angle: 0.1         # [rad] at O_b, -0.1 sgn(dtheta/dt) (Section 5.1)
      slip_rate_scale: 0.01   # [rad/s] sgn smoothed as tanh(dtheta/dt / scale)
      noise_xy: 0.01          # [m] bound of the uniform position noise
      noise_theta: 0.001      # [rad] bound of the uniform heading noise

/**/plc_bridge:
  ros__parameters:
    port: /dev/ttyS0          # RS-232 to the PLC (COM1 of the industrial PC)
    baudrate: 115200          # 8N1; a 26-byte feedback frame takes 2.3 ms (docs/plc-protocol.md)
    send_rate: 20.0           # [Hz] fixed command-frame rate, 4 frames per PLC watchdog (200 ms)
    command_timeout: 0.3      # [s] drive_command older than this: zero speed, steering held
    commander: configuration_controller   # the only node drive_command is taken from
    feedback_timeout: 0.2     # [s] no feedback frame for this long: link down in /diagnostics
    traction_joint: traction_joint
    steering_joint: steering_joint
    encoder:
      drive_counts_per_rev: 102400.0  # counts per drive-wheel revolution (4096/motor rev x 25:1)
      steer_counts_per_rad: 10430.378 # counts per steering radian (16-bit absolute, 65536/2pi)
    diagnostic_updater:
      period: 1.0             # [s] /diagnostics period
