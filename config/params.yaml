# Parameters of the kachaka_lidar_control node, every one at its default.
# GENERATED from the config dataclasses by `kachaka-lidar params --yaml`: do not edit;
# copy it and change your copy. Use:
#   ros2 run kachaka_lidar_control kachaka_lidar_control --ros-args --params-file FILE
# "/**" matches the node under any namespace or name remapping.
"/**":
  ros__parameters:
    # sector distance [m] below which a sector counts as blocked (policy threshold) (range 0.05..10)
    threshold: 1.0
    # linear speed [m/s] in FORWARD (the reactive planner's cruise speed) (range 0..0.3)
    forward_speed: 0.2
    # yaw rate magnitude [rad/s] in ROTATE_LEFT and ROTATE_RIGHT (range 0..1.57)
    turn_speed: 0.5
    # no valid scan for this long [s] stops the robot (watchdog) (range 0.05..5)
    scan_timeout: 0.5
    # rate [Hz] at which the current command is republished and the watchdog checked; the Kachaka drops a command after 0.3 s, so at least 5 Hz (range 5..100; read-only)
    control_rate: 10.0
    # planner that commands in FORWARD (reactive = the reference policy)
    planner: "reactive"
    # yaw of the laser frame in base_link [rad] (+pi/2 on the Kachaka) (range -3.14159..3.14159)
    laser_yaw: 1.5707963267948966
    # forward offset of the laser from base_link [m] (range -1..1)
    laser_x: 0.156
    # half-width of the front sector [rad] (15 degrees in the policy) (range 0.0174533..1.55334)
    front_half_angle: 0.2617993877991494
    # a sector with fewer valid readings than this is UNKNOWN, never clear (range 1..1000)
    min_valid_rays: 3
    # LaserScan input topic (the bridge's namespace may differ) (read-only)
    scan_topic: "/kachaka/lidar/scan"
    # Twist output topic (read-only)
    cmd_vel_topic: "/kachaka/manual_control/cmd_vel"
    # Odometry input, used to express goals in the robot frame (read-only)
    odom_topic: "/kachaka/odometry/odometry"
    # PoseStamped goal in the odometry frame (RViz's 2D Goal Pose) (read-only)
    goal_topic: "/goal_pose"
    # append every audit record to this JSON Lines file (empty: no file) (read-only)
    audit_log: ""
    # rate [Hz] of /diagnostics (range 0.1..10; read-only)
    diagnostics_rate: 1.0
    estimation:
      # robust estimation: REP 117 readings (too-close readings are obstacles), self-filter, Kalman filter with outlier gate; false = the reference policy's per-ray minima
      enabled: true
      # smooth the sector distances with the Kalman filter (only when enabled)
      kalman: true
      # a sector that is not CLEAR becomes CLEAR only beyond threshold + hysteresis [m]; 0 disables it (range 0..1)
      hysteresis: 0.05
      # standard deviation of a sector distance measurement [m] (assumed) (range 0.001..1; default assumed)
      noise: 0.02
      # standard deviation of the rate of change of a sector's closing speed [m/s^2] (Kalman process noise) (range 0.01..100; default assumed)
      accel_noise: 1.0
      # a measurement further than this many standard deviations from the prediction is an outlier and is not fused (it can still block: see docs/estimation.md) (range 1..100)
      gate: 3.0
      # after this many consecutive gated measurements of a sector its filter restarts at the measurement (a real change, not a spike) (range 1..100)
      gate_persistence: 2
      # points within this distance of the robot's footprint, behind its front edge, are the robot's own body and are dropped [m] (range 0..0.5; default assumed)
      self_filter_margin: 0.02
      # scan period [s] assumed when two stamps do not give a usable interval (range 0.001..10; default assumed)
      nominal_period: 0.1
      # a gap between scans longer than this [s] restarts the filters (range 0.01..60)
      max_gap: 1.0
    safety:
      # forward speed limit [m/s]; 0.3 is the Kachaka's full scale, never exceeded (range 0..0.3)
      max_linear_speed: 0.3
      # yaw rate limit [rad/s]; 1.57 is the Kachaka's full scale, never exceeded (range 0..1.57)
      max_angular_speed: 1.57
      # allow negative linear speed (off: the body blocks the LiDAR's rear view)
      allow_reverse: false
      # reverse speed limit [m/s] when allow_reverse is true (range 0..0.3)
      max_reverse_speed: 0.1
      # forward acceleration limit [m/s^2] (assumed: not published by the vendor) (range 0.01..5; default assumed)
      max_linear_accel: 0.5
      # comfort deceleration limit [m/s^2] (assumed) (range 0.01..5; default assumed)
      max_linear_decel: 0.5
      # yaw acceleration limit [rad/s^2] (assumed) (range 0.01..20; default assumed)
      max_angular_accel: 3.0
      # deceleration [m/s^2] allowed only to avoid a collision (assumed) (range 0.01..10; default assumed)
      emergency_decel: 1.5
      # yaw deceleration [rad/s^2] allowed only to avoid a collision (assumed) (range 0.01..40; default assumed)
      emergency_angular_decel: 6.0
      # distance [m] from the footprint the barrier keeps every obstacle point outside (range 0..0.5; default assumed)
      margin: 0.04
      # barrier rate [1/s]: the robot may approach a point at most at gamma*(h - margin) (range 0.01..20)
      gamma: 1.4
      # angular bins around base_link; one barrier row per bin (its closest point) (range 4..720; read-only)
      bins: 72
      # points farther than this from the footprint [m] are ignored by the filter (range 0.1..10)
      radius_of_interest: 1.0
      # QP weight [s/m] on changing the linear speed (larger: slow down less readily) (range 0.001..1000)
      weight_linear: 1.0
      # QP weight [s/rad] on changing the yaw rate (larger: steer less readily) (range 0.001..1000)
      weight_angular: 1.0
      # linear cost per unit of emergency deceleration slack in the QP; larger than any gain in the objective, so the emergency deceleration is used only when the comfort limits cannot avoid a collision (checked at start-up) (range 1..1e+06)
      emergency_cost: 20.0
      # casadi conic plugin of the QP (built once at start-up) (one of daqp|qpoases; read-only)
      solver: "daqp"
      # wall time [s] the QP may take; an overrun uses the closed-form fallback (range 1e-05..0.1)
      solver_budget: 0.005
      # scan-to-actuation delay [s]: scan age plus processing (assumed: one scan period) (range 0..1; default assumed)
      latency: 0.1
      # time [s] the base keeps executing a command when no new one arrives (kachaka.md) (range 0..2)
      command_hold: 0.3
      # clearance [m] the exact run-time check demands along the rolled-out trajectory (range 0..0.2; default assumed)
      check_margin: 0.01
      # largest displacement [m] of any footprint point between two checked poses (range 0.0001..0.05)
      check_step: 0.01
      # slack allowed when checking the QP answer against its own constraints (range 0..0.01)
      constraint_tolerance: 1.0e-06
      # output differing from the nominal by more than this [m/s, rad/s] is an intervention (range 0..0.1)
      intervention_tolerance: 1.0e-06
      # longest time [s] since the last output used for the acceleration limits (range 0.01..5)
      max_dt: 0.5
      # time [s] assumed since the last output when the caller's dt is not usable (range 0.001..1)
      default_dt: 0.1
