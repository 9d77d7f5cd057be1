name: bowl_can
description: Put the can into the bowl (a potted-meat box stands by as a distractor).
jitter: {xy: 0.01, yaw_deg: 10}
objects:
  - {id: can, kind: soup_can, xy: [0.45, -0.15]}
  - {id: bowl, kind: bowl, xy: [0.55, 0.18]}
  - {id: spam, kind: potted_meat, xy: [0.66, -0.05]}
