name: teleop_round_trip
description: "Direct teleoperation one gesture away: thumbs up takes control, the palm drives the gripper (a sweep to the left), thumbs up hands control back."
complexity: 0
scene: bowl_can
operator: "thumbsup | swipe left | thumbsup"
success: [{ee_toward: [0.0, -1.0, 0.0, 0.04]}, {mode: idle}]
