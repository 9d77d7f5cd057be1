name: grid9
description: The pointing experiment - 9 objects on a 3 x 3 grid 0.2 m apart (x 0.35/0.55/0.75, y -0.2/0/0.2), no jitter.
objects:
  - {id: g00, kind: soup_can, xy: [0.35, -0.20]}
  - {id: g01, kind: cube, xy: [0.35, 0.00]}
  - {id: g02, kind: potted_meat, xy: [0.35, 0.20]}
  - {id: g10, kind: cup, xy: [0.55, -0.20]}
  - {id: g11, kind: mug, xy: [0.55, 0.00]}
  - {id: g12, kind: cube, xy: [0.55, 0.20]}
  - {id: g20, kind: cube, xy: [0.75, -0.20]}
  - {id: g21, kind: potted_meat, xy: [0.75, 0.00]}
  - {id: g22, kind: soup_can, xy: [0.75, 0.20]}
