# A block at the table's near edge (bench/walk_scenes.py edge_0, seed 20261215): the report's
# single placement of its best contacts has no IK within the joint limits; another way of
# holding the same contacts (the grasp plane turned within its leeway) has.
name: near_edge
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
    size: [0.046386, 0.046386, 0.07]
    pose: {xyz: [0.482, 0.0459, 0.435], rpy: [0, 0, 0.0154]}
