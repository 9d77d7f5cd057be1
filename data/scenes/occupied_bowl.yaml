name: occupied_bowl
description: The bowl already holds a cube; the can should go in, so the bowl must be cleared first.
jitter: {xy: 0.01, yaw_deg: 10}
objects:
  - {id: bowl, kind: bowl, xy: [0.55, 0.15]}
  - {id: cube, kind: cube, in: bowl}
  - {id: can, kind: soup_can, xy: [0.45, -0.15]}
