name: tidy_three
description: "Tidy up - the three pointed objects go into the drawer, which is opened first and closed after (five, point at each)."
complexity: 3
scene: tidy
operator: "five; point can; point cube; point spam"
success: [{inside: [can, drawer]}, {inside: [cube, drawer]}, {inside: [spam, drawer]}, {closed: drawer}]
timeout_s: 200
