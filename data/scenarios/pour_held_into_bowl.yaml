name: pour_held_into_bowl
description: "Pour the held mug into the bowl (two, point at the bowl)."
complexity: 1
scene: pour
setup: [{action: pick, objects: [mug], side_grasp: true}]
operator: "two; point bowl"
success: [{contents_in: [mug, bowl, 0.5]}]
