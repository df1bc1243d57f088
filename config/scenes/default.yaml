# Default scene: the Puma 560 (its base column is the pedestal) beside a table
# holding a few blocks within reach.  Units m and rad; frame 'world'.
name: default
friction: 0.5
robot:
  base: {xyz: [0, 0, 0], rpy: [0, 0, 0]}
  start: [0, 1.5708, -1.5708, 0, 0, 0]      # Corke's qr ("ready"); the hand starts open
objects:
  - id: table
    shape: box
    size: [0.6, 1.0, 0.05]
    pose: {xyz: [0.75, 0, 0.375], rpy: [0, 0, 0]}
  - id: block_a                              # the default target
    shape: box
    size: [0.05, 0.05, 0.08]
    pose: {xyz: [0.6, 0.05, 0.44], rpy: [0, 0, 0.3]}
  - id: block_b
    shape: box
    size: [0.06, 0.12, 0.06]
    pose: {xyz: [0.62, -0.15, 0.43], rpy: [0, 0, 0]}
  - id: wedge
    shape: polyhedron                        # a triangular prism lying on its base
    vertices: [[-0.03, -0.04, 0], [0.03, -0.04, 0], [0, -0.04, 0.06],
               [-0.03, 0.04, 0], [0.03, 0.04, 0], [0, 0.04, 0.06]]
    faces: [[0, 1, 2], [3, 5, 4], [0, 3, 4, 1], [1, 4, 5, 2], [2, 5, 3, 0]]
    pose: {xyz: [0.72, 0.2, 0.4], rpy: [0, 0, 0.5]}
