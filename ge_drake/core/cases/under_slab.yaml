name: under_slab
description: >
  A green half-cylinder under a grey slab that bridges two grey cubes: the camera sees
  only a 2 cm strip of the target; the slab has to come off first.
objects:
  - {shape: half_cylinder, color: green, xy: [-0.53, 0.00], rpy_deg: [0, 0, 90], target: true}
  - {shape: cube, color: block, xy: [-0.50, -0.06]}
  - {shape: cube, color: block, xy: [-0.50, 0.06]}
  - {shape: slab, color: block, xyz: [-0.50, 0.00, 0.0626], rpy_deg: [0, 0, 90]}
