name: tight_row
description: >
  Five long blocks lying side by side with 4 mm gaps, the blue one in the middle: the gaps
  are narrower than a finger, so the row must be broken up.
objects:
  - {shape: long_block, color: block, xy: [-0.58, 0.0], rpy_deg: [90, 0, 0]}
  - {shape: long_block, color: block, xy: [-0.526, 0.0], rpy_deg: [90, 0, 0]}
  - {shape: long_block, color: blue, xy: [-0.472, 0.0], rpy_deg: [90, 0, 0], target: true}
  - {shape: long_block, color: block, xy: [-0.418, 0.0], rpy_deg: [90, 0, 0]}
  - {shape: long_block, color: block, xy: [-0.364, 0.0], rpy_deg: [90, 0, 0]}
