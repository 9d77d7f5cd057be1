name: pour_into_bowl
description: "Pour the mug into the bowl (two, point at the mug, point at the bowl)."
complexity: 2
scene: pour
operator: "two; point mug; point bowl"
success: [{contents_in: [mug, bowl, 0.5]}]
