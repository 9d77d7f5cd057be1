name: corrected_by_new_sentence
description: "A wrong object pointed at, then corrected by a new sentence: put the box into the bowl, then (while the arm is on its way) put the can into the bowl instead. The second intent supersedes the first."
complexity: 2
scene: bowl_can
operator: "pinch; point spam; point bowl | pinch; point can; point bowl"
success: [{inside: [can, bowl]}, {not_held: spam}]
timeout_s: 150
