# An L-shaped corridor 1.2 m wide: 6 m straight, then a left turn into a 4 m leg closed at its end.
# The goal sits at the end of the second leg.
name: corridor
description: "L-shaped corridor, 1.2 m wide: 6 m ahead, then 4 m to the left"
start: {x: 0.5, y: 0.0, yaw: 0.0}
goal: [6.0, 3.8]
polylines:
  - [[-0.2, -0.6], [6.6, -0.6], [6.6, 4.6]]                   # outer wall
  - [[-0.2, 0.6], [5.4, 0.6], [5.4, 4.6]]                     # inner wall
  - [[-0.2, -0.6], [-0.2, 0.6]]                               # closed behind the start
  - [[5.4, 4.6], [6.6, 4.6]]                                  # closed at the end
