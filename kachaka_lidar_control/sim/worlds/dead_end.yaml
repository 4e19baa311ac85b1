# A cul-de-sac: a 1.2 m wide, 3 m deep dead end opening into a 6 x 6 m hall. The robot starts at
# the mouth facing in; the policy must turn round at the end and come back out.
name: dead_end
description: "1.2 m x 3 m dead end opening into a 6 x 6 m hall"
start: {x: 0.6, y: 0.0, yaw: 0.0}
polygons:
  - [[-5.0, -3.0], [1.0, -3.0], [1.0, -0.6], [4.0, -0.6], [4.0, 0.6], [1.0, 0.6], [1.0, 3.0], [-5.0, 3.0]]
