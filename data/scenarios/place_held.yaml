name: place_held
description: "Put the held can down where the gripper is (grab with nothing pointed)."
complexity: 0
scene: bowl_can
setup: [{action: pick, objects: [can]}]
operator: "grab"
success: [{not_held: can}, {moved: [can, 0.0, 0.06]}]
