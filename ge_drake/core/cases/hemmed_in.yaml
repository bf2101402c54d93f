name: hemmed_in
description: >
  A red cube hemmed in on all four sides by grey cubes 5 mm away: no finger fits beside it
  along either axis; a non-target grasp or a push must open a side first.
objects:
  - {shape: cube, color: red, xy: [-0.50, 0.00], target: true}
  - {shape: cube, color: block, xy: [-0.445, 0.00]}
  - {shape: cube, color: block, xy: [-0.555, 0.00]}
  - {shape: cube, color: block, xy: [-0.50, 0.055]}
  - {shape: cube, color: block, xy: [-0.50, -0.055]}
  - {shape: cube, color: block, xy: [-0.445, 0.055]}
  - {shape: cube, color: block, xy: [-0.555, -0.055]}
