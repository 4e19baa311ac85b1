# Made by this project (docs/adversarial.md); run and judged by kachaka_lidar_control/data/adversarial/scenarios.yaml.
name: sudden_cat_beside
description: "A sudden obstacle at a front corner: a dead-end corridor 0.6 m wide, driven at 0.3 m/s, with a sofa in an alcove on the left. A cat (at the LiDAR's 0.105 m its front legs, one disc of r 15 mm) waits under the sofa, dashes out at 1.5 m/s at 2.92 s and sits down at 3.10 s 7 mm outside the left side line, just beside the front-left corner of a robot still braking for the end wall. The policy then turns left, towards the alcove, which sweeps the left side over the cat. Start at the origin facing +x."
start: {x: 0.0, y: 0.0, yaw: 0.0}
segments:
  - [2.0, -0.3, 2.0, 0.3]        # end wall
  - [-1.0, -0.3, 2.0, -0.3]      # right wall
  - [-1.0, 0.3, 0.9, 0.3]        # left wall, up to the alcove
  - [0.9, 0.3, 0.9, 0.4]         # the alcove's sides
  - [1.4, 0.3, 1.4, 0.4]
  - [1.4, 0.3, 2.0, 0.3]         # left wall after the alcove
  - [-1.0, -0.3, -1.0, 0.3]
boxes: [{center: [1.15, 0.55], size: [0.5, 0.3], label: sofa}]
movers:
  - {shape: circle, radius: 0.015, path: [[1.10, 0.55], [1.10, 0.142]], speed: 1.5, mode: once, delay: 2.828, label: cat}
