# Two targets for the walk through the graph (bench/walk_scenes.py edge_0 and prism_0):
# 'edge' is held by a later way of its best contacts, 'prism' by a later candidate.
name: walk_graph
friction: 0.5
robot:
  base: {xyz: [0, 0, 0], rpy: [0, 0, 0]}
  start: [0, 1.5708, -1.5708, 0, 0, 0]
objects:
  - id: table
    shape: box
    size: [0.6, 1.0, 0.05]
    pose: {xyz: [0.75, 0, 0.375], rpy: [0, 0, 0]}
  - id: edge
    shape: box
    size: [0.046386, 0.046386, 0.07]
    pose: {xyz: [0.482, 0.0459, 0.435], rpy: [0, 0, 0.0154]}
  - id: prism                                  # a triangular prism lying on a rectangular side
    shape: polyhedron
    vertices: [[-0.028423, -0.026564, 0], [0.028423, -0.026564, 0], [0, -0.026564, 0.049229],
               [-0.028423, 0.026564, 0], [0.028423, 0.026564, 0], [0, 0.026564, 0.049229]]
    faces: [[0, 1, 2], [5, 4, 3], [0, 3, 4, 1], [1, 4, 5, 2], [2, 5, 3, 0]]
    pose: {xyz: [0.5742, -0.1011, 0.4], rpy: [0, 0, -0.7202]}
  - id: box
    shape: box
    size: [0.05, 0.05, 0.1]
    pose: {xyz: [0.6664, 0.2286, 0.45], rpy: [0, 0, 0.58]}
