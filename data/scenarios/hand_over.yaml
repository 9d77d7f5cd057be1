name: hand_over
description: "Hand the held box to the user: an open hand held out palm up over the table; the robot brings the box above the palm and lets go when the hand closes on it."
complexity: 0
scene: bowl_can
setup: [{action: pick, objects: [spam]}]
operator: "offer 0.65,0.0,0.22; wait 5; grab; leave"
success: [{handed_over: [spam, 0.05]}, {not_held: spam}]
