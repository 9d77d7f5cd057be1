name: open_drawer
description: "Open the drawer by its handle (four, point at the drawer)."
complexity: 1
scene: drawer
operator: "four; point drawer"
success: [{open_at_least: [drawer, 0.8]}]
