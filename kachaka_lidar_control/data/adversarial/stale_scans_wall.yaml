# Made by this project (docs/adversarial.md); run and judged by kachaka_lidar_control/data/adversarial/scenarios.yaml.
name: stale_scans_wall
description: "Stale scans at full speed: a 1.2 m wide corridor closed 1.8 m ahead, driven at 0.3 m/s with the policy threshold at 0.25 m, so only the velocity filter brakes; from 4.7 s to 6.2 s the bridge serves the scan acquired at 4.6 s, stamp included (scenarios.yaml), when the end wall is about 0.3 m ahead of the nose. Then the policy turns. Start at the origin facing +x."
start: {x: 0.0, y: 0.0, yaw: 0.0}
segments:
  - [1.8, -0.6, 1.8, 0.6]        # end wall
  - [-1.0, -0.6, 1.8, -0.6]
  - [-1.0, 0.6, 1.8, 0.6]
  - [-1.0, -0.6, -1.0, 0.6]
