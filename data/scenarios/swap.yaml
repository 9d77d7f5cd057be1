name: swap
description: "User-study task 2 - swap the can and the bowl (three, point at the can, point at the bowl)."
complexity: 2
study: true
live: true
scene: swap
operator: "three; point can; point bowl"
success: [{at_start_of: [can, bowl]}, {at_start_of: [bowl, can]}]
timeout_s: 150
