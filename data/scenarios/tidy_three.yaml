name: tidy_three
description: "Tidy up - the three pointed objects are lined up side by side along the table edge (five, point at each)."
complexity: 3
scene: tidy
operator: "five; point can; point cube; point spam"
success: [{in_row: [can, cube, spam]}]
timeout_s: 200
