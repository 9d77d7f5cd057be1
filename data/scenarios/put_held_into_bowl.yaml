name: put_held_into_bowl
description: "Put the held can into the bowl (pinch, point at the bowl)."
complexity: 1
scene: bowl_can
setup: [{action: pick, objects: [can]}]
operator: "pinch; point bowl"
success: [{inside: [can, bowl]}]
