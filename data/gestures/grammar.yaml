# Gesture sentence grammar: what each action needs, and which action a gesture means in context.
# Loaded and validated by services/intent_fuser/grammar.py; edit freely, a mistake is refused at start.
#
# actions.<name>.slots: in sentence order. kind object (filled by pointing), location (a table
# point from pointing), parameter (a metric gesture). `where` names the catalogue properties of the
# object kinds that fit (data/domain.yaml: fixed, graspable, container, drawer, shape...), `accepts`
# and `rejects` narrow them by kind name;
# `optional` slots may stay empty; `default` (SI units) fills an empty parameter; `from_held`
# fills an object slot with what the gripper holds; `repeat` lets one slot take several objects;
# `contents_first`: pointing at a container that holds something means the thing inside (picking
# from a bowl), the pointing's runner-up if that is inside, else the first thing inside.
# `immediate: true`: the action fires once its gesture is held deliberately, without waiting for
# the hand to leave. Every action here has a tree module in services/bt_executor/actions/ (or is
# one the executor does itself: stop, teleop); the executor refuses to start otherwise.
#
# gestures.<gesture>: rules tried in order; the first whose `when` matches gives the action.
# Conditions: holding (bool), robot_busy (bool), objects_at_least (int), last_kind (kind of the last
# pointed object, or a list of kinds), last_open (bool: the last pointed object is open),
# palm_toward_robot (bool: the palm faces the robot now, as in a stop sign), palm_up (bool: the
# palm faces up now, held out to receive something).
# Every object kind and gesture named here must be in the domain catalogue (data/domain.yaml).

actions:
  # what the hand can move: a kind not fixed in place that the gripper can hold
  pick:   {slots: [{name: object, kind: object, where: &movable {fixed: false, graspable: true}, contents_first: true}]}
  place:  {slots: [{name: location, kind: location, optional: true}]}
  put:
    slots:
      - {name: object, kind: object, from_held: true, where: *movable}
      # things are put into the bowl or the drawer; mugs and cups are poured into
      - {name: container, kind: object, where: {container: true}, accepts: [bowl, drawer]}
  pour:
    slots:
      - {name: objects, kind: object, from_held: true, repeat: 1, where: *movable, rejects: [bowl]}  # too wide to pour from
      - {name: container, kind: object, where: {shape: vessel}}
      # the pouring angle: how far the container's axis dips below horizontal (0 = level, tilt 90 deg)
      - {name: angle, kind: parameter, source: roll, unit: rad, optional: true, default: 0.45}
  rotate:
    slots:
      - {name: object, kind: object, from_held: true, where: *movable}
      - {name: angle, kind: parameter, source: roll, unit: rad, optional: true, default: 1.5708}
  swap:
    slots:
      - {name: first, kind: object, where: *movable}
      - {name: second, kind: object, where: *movable}
  open:   {slots: [{name: drawer, kind: object, where: {drawer: true}}]}
  close:  {slots: [{name: drawer, kind: object, where: {drawer: true}}]}
  push:
    slots:
      - {name: object, kind: object, where: *movable}
      - {name: distance, kind: parameter, source: aperture, unit: m, optional: true, default: 0.1}
  move:
    slots:
      - {name: distance, kind: parameter, source: aperture, unit: m, optional: true, default: 0.1}
  stack:  {slots: [{name: objects, kind: object, repeat: 2, where: *movable, rejects: [bowl]}]}
  tidy:   {slots: [{name: objects, kind: object, repeat: 1, where: *movable, rejects: [bowl]}]}
  hand_over: {slots: [{name: object, kind: object, from_held: true, where: *movable}], immediate: true}
  teleop: {slots: [], immediate: true}
  stop:   {slots: [], immediate: true}

gestures:
  grab:
    - {when: {holding: true}, action: place}
    - {action: pick}
  pinch:
    - {when: {last_kind: [bowl, drawer]}, action: put}
    - {action: rotate}
  two:
    - {action: pour}
  three:
    - {when: {objects_at_least: 3}, action: stack}
    - {action: swap}
  four:
    - {when: {last_kind: drawer, last_open: true}, action: close}
    - {when: {last_kind: drawer}, action: open}
    - {action: push}
  five:
    - {when: {palm_toward_robot: true}, action: stop}  # the stop sign; a relaxed open hand is not
    - {when: {palm_up: true}, action: hand_over}  # held out to receive something
    - {action: tidy}
  thumbsup:
    - {action: teleop}
  swipe_left:  [{action: move}]
  swipe_right: [{action: move}]
  swipe_up:    [{action: move}]
  swipe_down:  [{action: move}]
