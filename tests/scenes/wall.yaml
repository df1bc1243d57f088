# A wall in front of the robot between the start pose (to the right) and the goal (to the
# left): turning joint 1 straight across sweeps the arm through it.
name: wall
friction: 0.5
robot:
  base: {xyz: [0, 0, 0], rpy: [0, 0, 0]}
  start: [-1.0, 0.4, -2.6, 0, 0, 0]
objects:
  - id: wall
    shape: box
    size: [0.5, 0.05, 0.5]
    pose: {xyz: [0.65, 0.0, 0.75], rpy: [0, 0, 0]}
