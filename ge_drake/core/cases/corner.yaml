name: corner
description: >
  An orange cylinder standing in the workspace's far corner, walled in by a grey slab on edge
  and a grey cube: grasps across either axis put a finger outside the map or on a wall.
objects:
  - {shape: cylinder, color: orange, xy: [-0.30, 0.198], target: true}
  - {shape: slab, color: block, xy: [-0.33, 0.1605], rpy_deg: [90, 0, 0]}
  - {shape: cube, color: block, xy: [-0.35, 0.200]}
