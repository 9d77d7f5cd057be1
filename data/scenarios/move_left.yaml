name: move_left
description: "A Cartesian move - a swipe to the operator's left moves the gripper 10 cm that way."
complexity: 0
scene: bowl_can
operator: "swipe left"
success: [{ee_moved: [0.0, -0.1, 0.0]}]
