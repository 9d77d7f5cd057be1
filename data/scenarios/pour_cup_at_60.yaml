name: pour_cup_at_60
description: "Pour the cup into the bowl at 60 degrees (two, point at the cup, point at the bowl, roll 60). The research system pours a can; a solid can cannot hold beads here, so a cup stands in."
complexity: 3
scene: pour_cup
operator: "two; point cup; point bowl; roll 60"
success: [{contents_in: [cup, bowl, 0.2]}]
