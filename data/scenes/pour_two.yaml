name: pour_two
description: A mug and a cup, each holding beads, and the bowl (pour both into the bowl).
jitter: {xy: 0.008, yaw_deg: 0}
objects:
  - {id: mug, kind: mug, xy: [0.42, -0.15], contents: {kind: bead, count: 4}}
  - {id: cup, kind: cup, xy: [0.42, 0.02], contents: {kind: bead, count: 3}}
  - {id: bowl, kind: bowl, xy: [0.62, 0.16]}
