# A living room of 6 m x 5 m, seen at the LiDAR's height (0.105 m): walls, furniture that reaches
# the floor as boxes, the dining table as its four legs only (the robot's 0.095 m body passes under).
name: room
description: "home-like 6 x 5 m living room: sofa, armchair, TV board, shelf, chest, dining table (legs), pot, lamp, stool"
start: {x: 2.5, y: 2.6, yaw: 0.0}
polygons:
  - [[0.0, 0.0], [6.0, 0.0], [6.0, 5.0], [0.0, 5.0]]          # the walls
labels:
  - {text: dining table (legs), at: [4.5, 2.7]}
  - {text: pot, at: [0.45, 4.15]}
  - {text: lamp, at: [5.55, 4.25]}
  - {text: stool, at: [1.6, 1.28]}
boxes:
  - {label: sofa, center: [1.6, 0.45], size: [2.2, 0.9]}
  - {label: armchair, center: [4.7, 0.75], size: [0.85, 0.85], yaw: 0.35}
  - {label: tv_board, center: [3.2, 4.78], size: [1.8, 0.44]}
  - {label: shelf, center: [5.8, 3.2], size: [0.4, 1.4]}
  - {label: chest, center: [0.2, 2.6], size: [0.4, 1.0]}
circles:
  # dining table 1.2 x 0.8 m, legs r = 0.03 m
  - [3.9, 2.3, 0.03]
  - [5.1, 2.3, 0.03]
  - [3.9, 3.1, 0.03]
  - [5.1, 3.1, 0.03]
  # a round plant pot and a floor lamp base
  - [0.45, 4.55, 0.22]
  - [5.55, 4.55, 0.15]
  # a low round stool
  - [1.6, 1.6, 0.18]
