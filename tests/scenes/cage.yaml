# A 5 cm cube in a close cage of thin posts on a table: ways to hold it are many and
# nearly all die in the push-out or the approach (a long walk, for the cancel tests: the
# first plan comes after about 15 s, with candidate 35).  The posts in the middle of two
# sides (post_e, post_f) came with the contacts drawn in along their regions: with the
# corner posts alone the cube is held by candidate 3 in under 3 s, between the posts.
name: cage
friction: 0.5
robot:
  base: {xyz: [0, 0, 0], rpy: [0, 0, 0]}
  start: [0, 1.5708, -1.5708, 0, 0, 0]
objects:
  - id: table
    shape: box
    size: [0.6, 1.0, 0.05]
    pose: {xyz: [0.75, 0, 0.375], rpy: [0, 0, 0]}
  - id: cube
    shape: box
    size: [0.05, 0.05, 0.05]
    pose: {xyz: [0.6, 0, 0.425], rpy: [0, 0, 0]}
  - id: post_a
    shape: box
    size: [0.012, 0.012, 0.14]
    pose: {xyz: [0.645, 0.045, 0.47], rpy: [0, 0, 0]}
  - id: post_b
    shape: box
    size: [0.012, 0.012, 0.14]
    pose: {xyz: [0.555, 0.045, 0.47], rpy: [0, 0, 0]}
  - id: post_c
    shape: box
    size: [0.012, 0.012, 0.14]
    pose: {xyz: [0.645, -0.045, 0.47], rpy: [0, 0, 0]}
  - id: post_d
    shape: box
    size: [0.012, 0.012, 0.14]
    pose: {xyz: [0.555, -0.045, 0.47], rpy: [0, 0, 0]}
  - id: post_e
    shape: box
    size: [0.012, 0.012, 0.14]
    pose: {xyz: [0.6, 0.045, 0.47], rpy: [0, 0, 0]}
  - id: post_f
    shape: box
    size: [0.012, 0.012, 0.14]
    pose: {xyz: [0.6, -0.045, 0.47], rpy: [0, 0, 0]}
