name: edge_pressed
description: >
  A yellow cube pressed against the workspace's low-x edge, with grey cubes on both sides
  along the edge: half the fingers' room lies outside the heightmap; the edge rule applies.
objects:
  - {shape: cube, color: yellow, xy: [-0.697, 0.02], target: true}
  - {shape: cube, color: block, xy: [-0.697, -0.034]}
  - {shape: cube, color: block, xy: [-0.697, 0.074]}
  - {shape: long_block, color: block, xy: [-0.64, 0.02], rpy_deg: [90, 0, 0]}
