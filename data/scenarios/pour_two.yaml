name: pour_two
description: "Pour the mug and then the cup into the bowl (two, point at the mug, the cup, the bowl)."
complexity: 3
scene: pour_two
operator: "two; point mug; point cup; point bowl"
success: [{contents_in: [mug, bowl, 0.5]}, {contents_in: [cup, bowl, 0.5]}]
timeout_s: 150
