name: rotate_spam_180
description: "Rotate the potted-meat box by 180 degrees where it stands (pinch, point at it, roll the hand 180 degrees). The research system counts it as S_c 3; here it is one object and one parameter."
complexity: 2
scene: bowl_can
operator: "pinch; point spam; roll 180"
success: [{turned: [spam, 180, 25]}, {moved: [spam, 0.0, 0.05]}, {not_held: spam}]
