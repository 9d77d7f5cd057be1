name: pour_cup
description: A cup holding beads, and the bowl (pour the cup into the bowl at a given angle). A soup can is solid here, so the cup stands in for the open can.
jitter: {xy: 0.008, yaw_deg: 0}
objects:
  - {id: cup, kind: cup, xy: [0.45, -0.12], contents: {kind: bead, count: 5}}
  - {id: bowl, kind: bowl, xy: [0.62, 0.12]}
