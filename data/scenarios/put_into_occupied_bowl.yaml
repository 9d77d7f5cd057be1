name: put_into_occupied_bowl
description: "User-study task 3 - put the can into the bowl, which holds a cube; the robot first takes the cube out."
complexity: 2
study: true
live: true
scene: occupied_bowl
operator: "pinch; point can; point bowl"
success: [{inside: [can, bowl]}]
timeout_s: 150
