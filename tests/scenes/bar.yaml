# A 300 x 25 x 15 mm bar lying across the front of the table, as the everyday items'
# evaluation placed it at seed 7, a box beside it: the report's contacts (the middles of the
# fingers' outer thirds, 200 mm apart) are beyond the fingers' reach, and the walk holds the
# bar with its contacts drawn in along their regions (tests/test_walk.py).
name: bar
friction: 0.5
robot:
  base: {xyz: [0, 0, 0], rpy: [0, 0, 0]}
  start: [0, 1.5708, -1.5708, 0, 0, 0]
objects:
  - id: table
    shape: box
    size: [0.6, 1.0, 0.05]
    pose: {xyz: [0.75, 0, 0.375], rpy: [0, 0, 0]}
  - id: bar
    shape: box
    size: [0.3, 0.025, 0.015]
    pose: {xyz: [0.57361, 0.04708, 0.4075], rpy: [0, 0, -1.690854]}
  - id: box
    shape: box
    size: [0.05, 0.05, 0.1]
    pose: {xyz: [0.363895, -0.024913, 0.45], rpy: [0, 0, 0.12716]}
