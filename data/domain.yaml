# The words of the domain, defined once: object kinds and their properties, gestures, and the
# state words of commands, intents and sentences. Loaded and validated by schemas/domain.py
# before anything starts; every service reads it from there (docs/conventions.md: how to add one).
#
# kinds.<name>:
#   size [x, y, z] m (axis-aligned extents in the object's frame, handles excluded), mass kg,
#   color [r, g, b, a] 0..1 (palette: colours given to successive objects of the kind instead),
#   shape: box | cylinder | sphere | vessel (a hollow cylinder: floor and wall) | tray (a drawer's
#     sliding tray in a fixed housing; needs `drawer`),
#   container: {capacity: objects it holds before it is full, wall: m, floor: m, segments: wall boxes},
#   fixed: never moves as a whole (not picked, not stacked on, not a load in the hand),
#   graspable: the gripper may hold it (false: loose contents like beads),
#   granular: loose contents (a container's load counts them 1/beads_per_unit; perception hides them),
#   handle: a handle on the object's +y side (vessels),
#   friction: [slide, spin, roll] where the default friction does not fit,
#   grasp: hints for the executor: yaw (any: round, the fingers may close from any side;
#     narrow_side: across the narrower horizontal side; or a fixed yaw, rad), at (centre | rim:
#     by the wall, for vessels wider than the gripper), opening (m, gripper width on approach),
#   drawer: {travel: m the tray slides out toward the robot (-x), lift: m tray bottom above the
#     table, handle_standoff: m handle bar in front of the tray's front face, handle_drop: m handle
#     bar height relative to the tray's rim}.

kinds:
  soup_can:  # YCB 005 tomato soup can: 66 mm x 101 mm
    size: [0.066, 0.066, 0.101]
    mass: 0.35
    color: [0.8, 0.15, 0.1, 1]
    shape: cylinder
    grasp: {yaw: any}
  potted_meat:  # YCB 010 potted meat can: 97 x 50 x 82 mm (long side along x)
    size: [0.097, 0.050, 0.082]
    mass: 0.37
    color: [0.2, 0.35, 0.8, 1]
    shape: box
  mug:  # 70 mm wide (a YCB 025 mug is 80+ mm, wider than the gripper); fingers along x, clear of the handle
    size: [0.070, 0.070, 0.085]
    mass: 0.15
    color: [0.9, 0.85, 0.3, 1]
    shape: vessel
    container: {capacity: 1, wall: 0.006, floor: 0.008, segments: 12}
    handle: true
    grasp: {yaw: 1.5707963267948966}
  cup:  # a 60 mm tumbler (YCB 065 cups family)
    size: [0.060, 0.060, 0.075]
    mass: 0.08
    color: [0.3, 0.8, 0.4, 1]
    shape: vessel
    container: {capacity: 1, wall: 0.006, floor: 0.008, segments: 12}
    grasp: {yaw: any}
  cube:
    size: [0.05, 0.05, 0.05]
    mass: 0.10
    color: [0.85, 0.3, 0.3, 1]
    palette: [[0.85, 0.25, 0.25, 1], [0.25, 0.7, 0.3, 1], [0.25, 0.4, 0.9, 1], [0.9, 0.8, 0.2, 1]]
    shape: box
  bowl:  # YCB 024 bowl: 159 mm x 53 mm, wider than the gripper: taken by its +x wall
    size: [0.16, 0.16, 0.055]
    mass: 0.45
    color: [0.95, 0.95, 0.9, 1]
    shape: vessel
    container: {capacity: 2, wall: 0.006, floor: 0.006, segments: 16}
    grasp: {at: rim, yaw: 1.5707963267948966, opening: 0.05}
  bead:
    size: [0.018, 0.018, 0.018]
    mass: 0.004
    color: [0.2, 0.6, 1.0, 1]
    shape: sphere
    graspable: false
    granular: true
    friction: [0.3, 0.005, 0.0001]
  drawer:  # the drawer's moving tray (its housing is fixed scenery)
    size: [0.20, 0.26, 0.10]
    mass: 0.6
    color: [0.6, 0.45, 0.3, 1]
    shape: tray
    container: {capacity: 3, wall: 0.006, floor: 0.006}
    fixed: true
    drawer: {travel: 0.16, lift: 0.012, handle_standoff: 0.045, handle_drop: 0.0}

# gestures: what the classifiers recognise. Static (hand shapes, gesture/static) in the order of
# the static classifier's classes; dynamic (palm motions, gesture/dynamic) with the direction of the
# stroke in sensor (Leap) axes: x right, y up, z toward the user. `none` is what a classifier says
# when it sees none of them. color: [r, g, b] 0..255, how the viewer shows it.
gestures:
  none: {color: [150, 150, 150]}
  static:
    grab: {color: [228, 26, 28]}
    pinch: {color: [55, 126, 184]}
    point: {color: [77, 175, 74]}
    two: {color: [152, 78, 163]}
    three: {color: [255, 127, 0]}
    four: {color: [166, 86, 40]}
    five: {color: [247, 129, 191]}
    thumbsup: {color: [0, 170, 170]}
  dynamic:
    swipe_up: {color: [31, 120, 180], direction: [0, 1, 0]}
    swipe_down: {color: [51, 160, 44], direction: [0, -1, 0]}
    swipe_left: {color: [227, 26, 28], direction: [-1, 0, 0]}
    swipe_right: {color: [255, 127, 0], direction: [1, 0, 0]}

# states: the life of each thing that has one; `live` states come before an `ended` one.
states:
  command: {live: [accepted, running], ended: [succeeded, failed, rejected, preempted]}  # a robot command (robot/state)
  intent: {live: [idle, running], ended: [succeeded, failed, refused, cancelled]}  # an intent in the executor (bt/status)
  sentence: {live: [building], ended: [complete, cancelled, timeout, rejected]}  # the sentence of an episode
