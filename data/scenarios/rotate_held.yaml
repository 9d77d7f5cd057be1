name: rotate_held
description: "Rotate the held box (a pinch with nothing pointed; the default quarter turn)."
complexity: 0
scene: bowl_can
setup: [{action: pick, objects: [spam]}]
operator: "pinch"
success: [{held: spam}, {turned: [spam, 90, 25]}]
