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
    # consecutive planner failures after which it stays replaced by reactive (N) (range 1..1000)
    planner_fail_limit: 3
    # consecutive good ticks a replaced planner needs before it commands again (M) (range 1..100000)
    planner_recover_ticks: 10
    # run planners other than reactive on a worker thread and wait for each call at most budget + max(budget, 5 ms); a call still running then is abandoned and reactive commands until it returns (false: call inline and wait, as simulations do)
    planner_worker: true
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
    # admit test-only planners (straight) as `planner`; never on a robot: they exist to test the safety layers (read-only)
    allow_test_planners: false
    # serve the Foxglove live view (docs/live.md) on loopback; a failure of the view never stops the node (read-only)
    live: false
    # TCP port of the live view's WebSocket server (with live:=true) (range 1..65535; read-only)
    live_port: 8765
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
      self_filter_margin: 0.003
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
      # time [s] the base keeps executing a command when no new one arrives (docs/robot.md) (range 0..2)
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
    motion:
      # time [s] from a command's decision to its effect at the base (docs/simulator.md, 'Delays and braking'); points are compensated to that instant (range 0..1; default assumed)
      actuation_delay: 0.06
      # points older than this [s] (now - scan stamp + actuation_delay) stop the robot; at least scan_timeout + actuation_delay (docs/safety.md) (range 0.05..5)
      max_point_age: 0.7
      # uncertainty [m per m] of motion dead-reckoned from the commands sent (where no odometry covers it); added to the margin by moving points towards the body (range 0..2; default assumed)
      dead_reckoning_error: 0.25
    memory:
      # remember points near the body after they leave the LiDAR's view (read-only)
      enabled: true
      # a remembered point expires this long [s] after it was last seen (range 0..60)
      duration: 5.0
      # points within this distance [m] of the footprint are remembered (range 0..1)
      radius: 0.3
      # remembered points are merged per cell of this size [m] (newest kept) (range 0.001..0.1; read-only)
      resolution: 0.01
      # a newer ray clears a remembered point when it reaches this much [m] beyond it (range 0..0.5)
      see_through_tolerance: 0.03
      # a turn whose swept area reaches space no ray has covered since start-up: refuse (the angular command becomes 0) or allow (docs/design.md) (one of refuse|allow; read-only)
      unobserved_turns: "refuse"
      # in FORWARD, a refused turn with no forward part becomes this straight speed [m/s] (the filter still judges it), so the robot observes the ring by driving; 0: it stops (range 0..0.3)
      observe_speed: 0.1
      # cell size [m] of the record of observed space (range 0.005..0.1; read-only)
      seen_cell: 0.02
      # rays mark observed space up to this range [m] (range 0.3..5; read-only)
      seen_range: 1.0
    closing:
      # stop while something within closing.range closes on the footprint faster than the robot's own motion explains (docs/safety.md, 'The clearance-rate stop') (read-only)
      enabled: true
      # points within this footprint distance [m] are judged (range 0.1..3)
      range: 1.0
      # a point closing faster than this [m/s], beyond the robot's own motion, is closing (range 0.05..2)
      rate: 0.3
      # the reference scan is the newest one at least this much [s] older than the current (range 0.05..1)
      baseline: 0.2
      # a reference older than this [s] is not used (no evidence until a newer one exists) (range 0.1..2)
      max_baseline: 0.5
      # the reference's rays must reach this much [m] beyond a point for its place to count as seen free (the range noise, about 3.5 standard deviations of two readings) (range 0..0.5)
      tolerance: 0.05
      # rays on each side of a point's bearing that must all have seen through its place (range 0..10)
      ray_margin: 2
      # fastest motion [m/s] a point may be explained by (its reference point is within this speed times the interval) (range 0.5..5)
      max_speed: 2.5
      # points that must be closing in one scan to engage the stop (range 1..50)
      min_points: 2
      # the stop lasts this long [s] after the last scan that saw something closing (range 0..5)
      hold: 0.5
    dwa:
      # wall time allowed per planning call [s]; an overrun falls back to reactive (range 0.001..0.1)
      budget: 0.03
      # supervisor front threshold [m] while this planner drives (replaces `threshold`) (range 0.1..3)
      guard_distance: 0.2
      # room [m] kept before the guard: the planner slows so that it can stop (after one control period of latency) this far before the front sector reaches guard_distance (range 0..1)
      guard_buffer: 0.05
      # samples of v across the dynamic window (range 2..50)
      linear_samples: 7
      # samples of w across the dynamic window (range 3..101)
      angular_samples: 15
      # time [s] the acceleration limits are applied over to size the window; the control period (0.1 s) is the paper's window, never go below it (range 0.05..2)
      window_time: 0.1
      # rollout duration [s] (range 0.2..5)
      horizon: 1.5
      # rollout step [s] (range 0.02..0.5)
      time_step: 0.1
      # body-to-point distance [m] counted as a collision in the rollout (range 0..0.5)
      safety_margin: 0.04
      # weight of the heading term (range 0..100)
      heading_weight: 1.0
      # weight of the clearance term (range 0..100)
      clearance_weight: 0.6
      # weight of the velocity term (range 0..100)
      velocity_weight: 0.4
      # clearance [m] beyond which more room scores no better (range 0.05..5)
      clearance_cap: 0.6
      # bearing bins of the nearest-point reduction (bounds the rollout cost) (range 16..1440)
      point_bins: 120
      # highest forward speed sampled [m/s] (capped by the bounds) (range 0..0.3)
      speed: 0.3
      # distance [m] of the exploring target and of the carrot (range 0.2..10)
      lookahead: 2.0
      # free corridor [m] toward the goal below which the heading aims at the free direction closest to the goal instead (range 0.1..10)
      carrot_distance: 1.0
      # the carrot keeps its previous side while that side is open and at most this much farther [rad] from the goal's bearing than the best one (0: no memory) (range 0..3.14159)
      carrot_hold: 0.6
      # when exploring, score lost per pi of turn when choosing the open direction (range 0..10)
      explore_turn_penalty: 0.3
      # distance to the goal [m] at which the planner stops (range 0..5)
      goal_tolerance: 0.15
    gap:
      # wall time allowed per planning call [s]; an overrun falls back to reactive (range 0.001..0.1)
      budget: 0.02
      # supervisor front threshold [m] while this planner drives (replaces `threshold`) (range 0.1..3)
      guard_distance: 0.2
      # room [m] kept before the guard: the planner slows so that it can stop (after one control period of latency) this far before the front sector reaches guard_distance (range 0..1)
      guard_buffer: 0.05
      # forward speed in open space [m/s] (capped by the motion bounds) (range 0..0.3)
      speed: 0.3
      # yaw rate per radian of heading error [1/s] (range 0.1..10)
      heading_gain: 1.5
      # free distance ahead [m] at which the forward speed reaches 0 (range 0..3)
      stop_distance: 0.3
      # free distance ahead [m] from which the full speed is used (range 0.05..5)
      slow_distance: 0.9
      # body-to-point distance [m] the command check treats as a collision (keep it above the safety filter's margin so the filter is not the one refusing) (range 0..0.5)
      check_margin: 0.06
      # duration [s] over which the chosen command's arc is checked (0 disables the check) (range 0..5)
      check_horizon: 1.0
      # distance to the goal [m] at which the planner stops (range 0..5)
      goal_tolerance: 0.15
      # number of candidate directions over 360 degrees (range 16..1440)
      bins: 180
      # half-angle of the directions considered [rad] (range 0.174533..3.14159)
      fov: 2.0943951023931953
      # free distance cap [m] (range 0.3..10)
      max_range: 3.0
      # clearance beyond the robot half-width [m] a free direction keeps (range 0..0.5)
      safety_margin: 0.06
      # radius of the safety bubble around the closest point [m] (keep it below half the narrowest opening to pass; the corridor already keeps the body clear) (range 0..2)
      bubble_radius: 0.2
      # free distance [m] above which a direction belongs to a gap (range 0.05..10)
      gap_threshold: 0.8
      # blend between the gap's deepest direction (0) and the goal's bearing (1) (range 0..1)
      goal_weight: 0.7
      # gap score lost per pi of turn to its aim (range 0..10)
      turn_weight: 0.2
      # gap score bonus for the gap holding the previous aim (range 0..10)
      stickiness: 0.1
      # the goal is clipped this far [rad] inside the gap's edges (range 0..0.785398)
      edge_inset: 0.06981317007977318
    straight:
      # wall time allowed per planning call [s] (range 0.001..0.1)
      budget: 0.005
      # supervisor front threshold [m] while this planner drives (low on purpose: the safety filter is what is under test) (range 0.15..3)
      guard_distance: 0.15
    vfh:
      # wall time allowed per planning call [s]; an overrun falls back to reactive (range 0.001..0.1)
      budget: 0.02
      # supervisor front threshold [m] while this planner drives (replaces `threshold`) (range 0.1..3)
      guard_distance: 0.2
      # room [m] kept before the guard: the planner slows so that it can stop (after one control period of latency) this far before the front sector reaches guard_distance (range 0..1)
      guard_buffer: 0.05
      # forward speed in open space [m/s] (capped by the motion bounds) (range 0..0.3)
      speed: 0.3
      # yaw rate per radian of heading error [1/s] (range 0.1..10)
      heading_gain: 1.5
      # free distance ahead [m] at which the forward speed reaches 0 (range 0..3)
      stop_distance: 0.3
      # free distance ahead [m] from which the full speed is used (range 0.05..5)
      slow_distance: 0.9
      # body-to-point distance [m] the command check treats as a collision (keep it above the safety filter's margin so the filter is not the one refusing) (range 0..0.5)
      check_margin: 0.06
      # duration [s] over which the chosen command's arc is checked (0 disables the check) (range 0..5)
      check_horizon: 1.0
      # distance to the goal [m] at which the planner stops (range 0..5)
      goal_tolerance: 0.15
      # number of polar histogram sectors over 360 degrees (range 16..720)
      bins: 72
      # radius of the active window [m]: points farther away are ignored by the histogram (range 0.3..10)
      window_radius: 2.0
      # enlargement beyond the robot half-width [m] (r_s = half_width + margin) (range 0..0.5)
      safety_margin: 0.06
      # histogram value [weighted degrees] below which a blocked sector becomes free (range 0..1000)
      low_threshold: 1.0
      # histogram value [weighted degrees] above which a free sector becomes blocked (range 0..1000)
      high_threshold: 2.5
      # valleys wider than this [rad] are wide (s_max of the paper) (range 0.0872665..3.14159)
      wide_valley: 0.6981317007977318
      # cost weight mu1 of the deviation from the target (range 0..100)
      target_weight: 5.0
      # cost weight mu2 of the deviation from the heading (range 0..100)
      current_weight: 2.0
      # cost weight mu3 of the change of chosen direction (range 0..100)
      previous_weight: 2.0
      # when exploring, score lost per pi of turn when choosing the open direction (range 0..10)
      explore_turn_penalty: 0.3
