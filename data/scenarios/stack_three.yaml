name: stack_three
description: "Stack the three cubes, the first pointed at the bottom (three, point at each cube)."
complexity: 3
scene: stack
operator: "three; point cube_red; point cube_green; point cube_blue"
success: [{on_top: [cube_green, cube_red]}, {on_top: [cube_blue, cube_green]}]
timeout_s: 150
