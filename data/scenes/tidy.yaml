name: tidy
description: Tidy up - three objects on the table, a bowl and a drawer to put them in.
jitter: {xy: 0.008, yaw_deg: 8}
objects:
  - {id: can, kind: soup_can, xy: [0.42, -0.05]}
  - {id: cube, kind: cube, xy: [0.55, -0.15]}
  - {id: spam, kind: potted_meat, xy: [0.40, -0.28]}
  - {id: bowl, kind: bowl, xy: [0.45, 0.22]}
  - {id: drawer, kind: drawer, xy: [0.70, 0.12], open: 0.0}
