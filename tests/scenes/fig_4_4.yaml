# Like fig. 4.4 of the report: a block beside the target that the straight approach
# brushes; local control (eq. 3.12) moves the wrist away from it.
name: fig_4_4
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
    size: [0.03, 0.03, 0.1]
    pose: {xyz: [0.67, -0.05, 0.45], rpy: [0, 0, 0]}
