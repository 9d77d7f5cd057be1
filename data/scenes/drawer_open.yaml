name: drawer_open
description: The drawer scene with the drawer already pulled open (for closing it, or putting into it directly).
jitter: {xy: 0.01, yaw_deg: 8}
objects:
  - {id: drawer, kind: drawer, xy: [0.68, 0.25], open: 1.0}
  - {id: spam, kind: potted_meat, xy: [0.45, -0.12]}
