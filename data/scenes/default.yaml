name: default
description: Everything at once - can, potted-meat box, mug, cup, two cubes, a bowl and a drawer.
jitter: {xy: 0.005, yaw_deg: 5}
objects:
  - {id: can, kind: soup_can, xy: [0.42, -0.02]}
  - {id: spam, kind: potted_meat, xy: [0.62, 0.02]}
  - {id: mug, kind: mug, xy: [0.40, 0.20]}
  - {id: cup, kind: cup, xy: [0.75, 0.05]}
  - {id: cube_red, kind: cube, xy: [0.72, -0.08], color: [0.85, 0.25, 0.25, 1]}
  - {id: cube_green, kind: cube, xy: [0.33, -0.12], color: [0.25, 0.7, 0.3, 1]}
  - {id: bowl, kind: bowl, xy: [0.58, 0.24]}
  - {id: drawer, kind: drawer, xy: [0.68, -0.26], open: 0.0}
