# bench/walk_scenes.py prism_2 of seed 7: a triangular prism lying on a side; an unsnapped
# 2-D union once blocked one whole end face of it.
# prism on a side (bench/walk_scenes.py, seed 7)
name: prism_2
friction: 0.5
robot:
  base:
    xyz:
    - 0
    - 0
    - 0
    rpy:
    - 0
    - 0
    - 0
  start:
  - 0
  - 1.5708
  - -1.5708
  - 0
  - 0
  - 0
objects:
- id: table
  shape: box
  size:
  - 0.6
  - 1.0
  - 0.05
  pose:
    xyz:
    - 0.75
    - 0
    - 0.375
    rpy:
    - 0
    - 0
    - 0
- id: target
  shape: polyhedron
  vertices:
  - - -0.034955002834343926
    - -0.036889928788206294
    - 0.0
  - - 0.034955002834343926
    - -0.036889928788206294
    - 0.0
  - - 0.0
    - -0.036889928788206294
    - 0.06054384088779779
  - - -0.034955002834343926
    - 0.036889928788206294
    - 0.0
  - - 0.034955002834343926
    - 0.036889928788206294
    - 0.0
  - - 0.0
    - 0.036889928788206294
    - 0.06054384088779779
  faces:
  - - 0
    - 1
    - 2
  - - 5
    - 4
    - 3
  - - 0
    - 3
    - 4
    - 1
  - - 1
    - 4
    - 5
    - 2
  - - 2
    - 5
    - 3
    - 0
  pose:
    xyz:
    - 0.5698
    - 0.1174
    - 0.4
    rpy:
    - 0
    - 0
    - -1.7888
- id: box_0
  shape: box
  size:
  - 0.05
  - 0.05
  - 0.1
  pose:
    xyz:
    - 0.636
    - 0.2613
    - 0.45
    rpy:
    - 0
    - 0
    - -0.9121
