name: stacked_on_target
description: >
  A grey cube sits on top of a violet slab: the target shows only around the cube, and a
  grasp at the mask's centre would close on the cube.
objects:
  - {shape: slab, color: violet, xy: [-0.50, -0.02], target: true}
  - {shape: cube, color: block, xyz: [-0.50, -0.02, 0.0503]}
  - {shape: cube, color: block, xy: [-0.42, -0.02]}
