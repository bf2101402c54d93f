name: fenced
description: >
  A red tile lying flat between two grey long blocks lying on their sides 3 mm away, and a
  slab across one end: only a grasp along the fence fits, if any.
objects:
  - {shape: tile, color: red, xy: [-0.45, 0.05], rpy_deg: [0, 90, 0], target: true}
  - {shape: long_block, color: block, xy: [-0.45, -0.0083], rpy_deg: [0, 90, 0]}
  - {shape: long_block, color: block, xy: [-0.45, 0.1083], rpy_deg: [0, 90, 0]}
  - {shape: slab, color: block, xy: [-0.372, 0.05], rpy_deg: [0, 0, 90]}
