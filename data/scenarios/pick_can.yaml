name: pick_can
description: "Pick the can (grab, point at the can)."
complexity: 1
scene: bowl_can
operator: "grab; point can"
success: [{held: can}]
