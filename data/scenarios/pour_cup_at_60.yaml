name: pour_can_at_60
description: "Pour the can into the bowl at 60 degrees (two, point at the can, point at the bowl, roll 60)."
complexity: 3
scene: pour_can
operator: "two; point can; point bowl; roll 60"
success: [{contents_in: [can, bowl, 0.2]}]
