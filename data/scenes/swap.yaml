name: swap
description: Swap the places of the can and the bowl (needs a free spot in between).
jitter: {xy: 0.01, yaw_deg: 10}
objects:
  - {id: can, kind: soup_can, xy: [0.45, -0.18]}
  - {id: bowl, kind: bowl, xy: [0.55, 0.16]}
