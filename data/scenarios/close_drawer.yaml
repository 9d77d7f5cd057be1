name: close_drawer
description: "Close the open drawer (the same gesture: four means close when the drawer is open)."
complexity: 1
scene: drawer_open
operator: "four; point drawer"
success: [{closed: drawer}]
