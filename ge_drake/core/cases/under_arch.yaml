name: under_arch
description: >
  An indigo half-cylinder inside the cut-out of a grey arch: the arch covers half of it;
  the camera sees the other half.
objects:
  - {shape: half_cylinder, color: indigo, xy: [-0.55, -0.07], target: true}
  - {shape: arch, color: block, xy: [-0.55, -0.10]}
  - {shape: cube, color: block, xy: [-0.55, -0.16]}
