# Access control for the secure profile (services/router/node.py: AclPolicy -> zenoh access_control).
# Deny by default. Every principal listed here may observe `read` (subscribe, query, receive) and
# declare its own health token @<ns>/health/<name> and stats queryable @<ns>/stats/<name>,
# put its own input log <ns>/input_log/<name> (what it consumed, for replay --check);
# it may put/delete ONLY its `publish` topics. An authenticated user not listed may do nothing.
# Topics are relative to the namespace (gb/robot/cmd is `robot/cmd`). Every topic has one publisher,
# except robot/stop: any station that must be able to halt the arm (the operator's stop key, the
# viewer, the executor) may put it, and nothing but a stop travels on it.
identity: username          # or cert_common_name (mutual TLS: the client certificate's CN)
default_permission: deny
read: ["**"]
principals:
  hand_source:       {publish: [hand/frame, camera/image]}  # the hand source (operator or camera), and only it
  static_classifier: {publish: [gesture/static]}
  swipe_detector:    {publish: [gesture/dynamic]}
  intent_fuser:      {publish: [deixis, sentence, intent, feedback, robot/teleop]}
  bt_executor:       {publish: [robot/cmd, bt/status, robot/stop]}  # the only one that may command the robot
  sim_robot:         {publish: [robot/state, sim/state, sim/geometry, sim/links]}
  pose_source:       {publish: [scene/objects]}
  recorder:          {}                                # read-only
  viewer:            {publish: [robot/stop]}           # otherwise read-only (also for echo / ps by hand)
  operator:          {publish: [robot/stop, calibration/prompt]}  # the operator station: its stop key (`gesturebot stop`), `gesturebot calibrate --live`
  runner:            {services: []}                    # the supervisor's health watcher: read-only
