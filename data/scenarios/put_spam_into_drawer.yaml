name: put_spam_into_drawer
description: "Put the potted-meat box into the open drawer (pinch, point at the box, point at the drawer)."
complexity: 2
scene: drawer_open
operator: "pinch; point spam; point drawer"
success: [{inside: [spam, drawer]}]
