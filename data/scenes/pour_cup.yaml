name: pour_can
description: An open soup can holding beads, and the bowl (pour the can into the bowl at a given angle).
jitter: {xy: 0.008, yaw_deg: 0}
objects:
  - {id: can, kind: soup_can, xy: [0.45, -0.12], contents: {kind: bead, count: 5}}
  - {id: bowl, kind: bowl, xy: [0.62, 0.12]}
