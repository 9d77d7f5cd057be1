name: drawer
description: Open the drawer by its handle, put the potted-meat box in, close it. The tray slides 0.16 m toward the robot (-x); its handle bar runs along y.
jitter: {xy: 0.01, yaw_deg: 8}
objects:
  - {id: drawer, kind: drawer, xy: [0.68, 0.25], open: 0.0}
  - {id: spam, kind: potted_meat, xy: [0.45, -0.12]}
