name: dense_grid
description: >
  A 3 x 3 grid of touching blocks of mixed shapes with the green cube at its centre, a prism
  and a cylinder among them: coordination-04 made harder.
objects:
  - {shape: cube, color: green, xy: [-0.45, 0.10], target: true}
  - {shape: cube, color: block, xy: [-0.40, 0.10]}
  - {shape: cube, color: block, xy: [-0.50, 0.10]}
  - {shape: cylinder, color: block, xy: [-0.45, 0.15]}
  - {shape: cube, color: block, xy: [-0.45, 0.05]}
  - {shape: prism, color: block, xy: [-0.38, 0.151]}
  - {shape: cube, color: block, xy: [-0.50, 0.05]}
  - {shape: cube, color: block, xy: [-0.40, 0.05]}
  - {shape: half_cylinder, color: block, xy: [-0.50, 0.15]}
