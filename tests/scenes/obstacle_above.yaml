# A shelf above the target: the hand cannot back straight up out of the grasp (report 4.1).
name: obstacle_above
friction: 0.5
robot:
  base: {xyz: [0, 0, 0], rpy: [0, 0, 0]}
  start: [0, 1.5708, -1.5708, 0, 0, 0]
objects:
  - id: table
    shape: box
    size: [0.6, 1.0, 0.05]
    pose: {xyz: [0.75, 0, 0.375], rpy: [0, 0, 0]}
  - id: target
    shape: box
    size: [0.04, 0.04, 0.05]
    pose: {xyz: [0.6, 0.0, 0.425], rpy: [0, 0, 0]}
  - id: shelf                                # over the target, just clear of the final arm
    shape: box
    size: [0.045, 0.12, 0.02]
    pose: {xyz: [0.6825, 0.0, 0.668], rpy: [0, 0, 0]}
