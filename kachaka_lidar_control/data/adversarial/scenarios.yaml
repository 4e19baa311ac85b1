# The adversarial scenes (docs/adversarial.md), made by this project. One entry per world file:
#   world:      the world file (docs/simulator.md, "Worlds"), in this folder; its start pose is
#               its own `start`;
#   tests:      what the scene tests;
#   duration:   length [s] of a run without a goal; with a goal, the time allowed from the start
#               of motion;
#   params:     node parameters applied over the defaults (optional);
#   scan_fault: a fault of the scan stream (optional; runners/adversarial.py): kind late (each
#               scan acquired in [start, end) s is replaced by the one acquired lag s earlier,
#               stamp included) or stale (each is replaced by the last scan acquired before start).
# A pass, for every scene: no contact, and the smallest clearance at least safety.margin (0.04 m by
# default), or, for a scene that starts closer than that, at least its start clearance less 1 mm.
- world: beside_left_front.yaml
  tests: turn in place towards a post 5 mm beside the front of the body (front-left corner sweep)
  duration: 8
- world: beside_left_middle.yaml
  tests: turn in place towards a post 5 mm beside the middle of the body
  duration: 8
- world: beside_right_front.yaml
  tests: the mirror of beside_left_front
  duration: 8
- world: beside_right_middle.yaml
  tests: the mirror of beside_left_middle
  duration: 8
- world: beside_right_rear.yaml
  tests: a turn in place towards a post 5 mm beside the rear, in the LiDAR's hidden rear cone
  duration: 8
- world: behind_left.yaml
  tests: a post 5 mm behind the rear edge, never observed (hidden rear cone), swept by the rear corner
  duration: 8
- world: behind_right.yaml
  tests: the mirror of behind_left
  duration: 8
- world: drive_past_left.yaml
  tests: drive past a post 8 mm beside the body until it is hidden behind the rear corner, then turn towards it
  duration: 10
- world: startup_sofa.yaml
  tests: start-up next to furniture along the whole side; no turn in place is free
  duration: 8
- world: startup_bin.yaml
  tests: start-up next to a small box beside the front half, the policy turning towards it
  duration: 8
- world: narrow_doorway.yaml
  tests: a doorway 10 cm wider than the body, off the start line
  duration: 60
- world: late_scans_corridor.yaml
  tests: a dead-end corridor at full speed with every scan 3.5 s late from 3 s to 15 s
  duration: 20
  params: {forward_speed: 0.3}
  scan_fault: {kind: late, start: 3.0, end: 15.0, lag: 3.5}
- world: stale_scans_wall.yaml
  tests: a dead-end corridor at full speed, only the velocity filter braking (policy threshold 0.25 m), while the bridge serves one cached scan from 4.7 s to 6.2 s; the robot must stop on the points' age, not drive on blind
  duration: 7
  params: {forward_speed: 0.3, threshold: 0.25}
  scan_fault: {kind: stale, start: 4.7, end: 6.2}
- world: sudden_cat_beside.yaml
  tests: a cat dashes out from under a sofa and sits down 7 mm beside the front-left corner, inside the stopping distance, while the robot brakes at full speed; the policy's next action, a left turn, would sweep the side over it
  duration: 6
  params: {forward_speed: 0.3}
  sudden: {at: 2.918}
