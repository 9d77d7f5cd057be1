name: stack
description: Three cubes to stack into a tower.
jitter: {xy: 0.01, yaw_deg: 15}
objects:
  - {id: cube_red, kind: cube, xy: [0.42, -0.18], color: [0.85, 0.25, 0.25, 1]}
  - {id: cube_green, kind: cube, xy: [0.58, -0.02], color: [0.25, 0.7, 0.3, 1]}
  - {id: cube_blue, kind: cube, xy: [0.45, 0.18], color: [0.25, 0.4, 0.9, 1]}
