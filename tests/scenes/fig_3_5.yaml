# Like fig. 3.5 of the report: a small target on the table with a block between it and
# the robot base, close enough that the ideal grasp's wrist meets the table and its
# upper fingers meet the block (approach from the robot's side).
name: fig_3_5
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
    pose: {xyz: [0.62, 0.0, 0.425], rpy: [0, 0, 0]}
  - id: block
    shape: box
    size: [0.03, 0.04, 0.07]
    pose: {xyz: [0.585, 0.065, 0.435], rpy: [0, 0, 0]}
