name: put_into_bowl
description: "User-study task 1 - put the can into the bowl (pinch, point at the can, point at the bowl)."
complexity: 2
study: true
live: true
scene: bowl_can
operator: "pinch; point can; point bowl"
success: [{inside: [can, bowl]}]
