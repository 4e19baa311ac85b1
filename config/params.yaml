# Parameters of the kachaka_lidar_control node, every one at its default.
# GENERATED from the config dataclasses by `kachaka-lidar params --yaml`: do not edit;
# copy it and change your copy. Use: ros2 run kachaka_lidar_control kachaka_lidar_control
#   --ros-args --params-file params.yaml
"/**":
  ros__parameters:
    # yaw of the laser frame in base_link [rad] (+pi/2 on the Kachaka) (range -3.14159..3.14159)
    laser_yaw: 1.5707963267948966
    # forward offset of the laser from base_link [m] (range -1..1)
    laser_x: 0.156
    # half-width of the front sector [rad] (15 degrees in the policy) (range 0.0174533..1.55334)
    front_half_angle: 0.2617993877991494
    # a sector with fewer valid readings than this is UNKNOWN, never clear (range 1..1000)
    min_valid_rays: 3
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
