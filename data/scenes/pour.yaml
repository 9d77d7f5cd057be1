name: pour
description: Pour the mug's contents (6 beads) into the bowl. Grasp the mug from the side (approach along +y), tilt about world y.
jitter: {xy: 0.008, yaw_deg: 0}
objects:
  - {id: mug, kind: mug, xy: [0.45, -0.12], contents: {kind: bead, count: 6}}
  - {id: bowl, kind: bowl, xy: [0.62, 0.12]}
