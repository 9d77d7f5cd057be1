name: put_into_closed_drawer
description: "Put the box into the closed drawer; the robot opens it first."
complexity: 2
scene: drawer
operator: "pinch; point spam; point drawer"
success: [{inside: [spam, drawer]}]
timeout_s: 150
