# The wall scene with a ceiling over it: the way over the wall is a slot between the
# wall's top and the ceiling.
name: narrow
friction: 0.5
robot:
  base: {xyz: [0, 0, 0], rpy: [0, 0, 0]}
  start: [-1.0, 0.4, -2.6, 0, 0, 0]
objects:
  - id: wall
    shape: box
    size: [0.5, 0.05, 0.5]
    pose: {xyz: [0.65, 0.0, 0.75], rpy: [0, 0, 0]}
  - id: ceiling
    shape: box
    size: [0.8, 0.8, 0.05]
    pose: {xyz: [0.55, 0.0, 1.85], rpy: [0, 0, 0]}
