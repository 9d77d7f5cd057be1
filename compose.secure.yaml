# The secure profile: every service is a *client* of one Zenoh router that authenticates each one
# (user/password from data/secure/users.txt) and enforces data/secure/policy.yaml (deny by
# default; only bt_executor may put robot/cmd, only hand_source may put hand/frame).
#
#   GB_BUS_CONFIG=data/secure/bus/runner.yaml gesturebot up -f compose.secure.yaml [--profile record]
#
# A separate file because a Compose profile can add services but not change the commands (--bus)
# of the default ones in compose.yaml. The order mirrors compose.yaml: the router first, consumers
# before sources, the simulator (the clock) last. The credentials are DEMO credentials (data/secure/README.md, docs/security.md).
name: gesturebot-secure

x-gesturebot:
  backoff_factor: 2
  backoff_max: 10s

x-service: &service
  working_dir: .
  restart: on-failure
  deploy:
    restart_policy: {delay: 100ms, max_attempts: 10, window: 10s}
  healthcheck: {interval: 500ms, retries: 3, start_period: 30s}
  stop_grace_period: 10s

x-behind-router: &behind_router
  router: {condition: service_healthy}
  recorder: {condition: service_healthy, required: false}

services:
  router:
    <<: *service
    command: gesturebot service router --config data/secure/router.yaml --bus data/secure/bus/router.yaml

  static_classifier:
    <<: *service
    command: gesturebot service static_classifier --bus data/secure/bus/static_classifier.yaml
    depends_on: *behind_router

  swipe_detector:
    <<: *service
    command: gesturebot service swipe_detector --bus data/secure/bus/swipe_detector.yaml
    depends_on: *behind_router

  intent_fuser:
    <<: *service
    command: gesturebot service intent_fuser --bus data/secure/bus/intent_fuser.yaml
    depends_on:
      <<: *behind_router
      static_classifier: {condition: service_healthy}
      swipe_detector: {condition: service_healthy}

  bt_executor:
    <<: *service
    command: gesturebot service bt_executor --bus data/secure/bus/bt_executor.yaml
    depends_on:
      <<: *behind_router
      intent_fuser: {condition: service_healthy}

  pose_source:
    <<: *service
    command: gesturebot service pose_source --bus data/secure/bus/pose_source.yaml
    depends_on:
      <<: *behind_router
      intent_fuser: {condition: service_healthy}
      bt_executor: {condition: service_healthy}

  sim_robot:
    <<: *service
    command: gesturebot service sim_robot --clock wall --bus data/secure/bus/sim_robot.yaml
    environment:
      MUJOCO_GL: egl
    depends_on:
      <<: *behind_router
      hand_source: {condition: service_healthy, required: false}
      hand_camera: {condition: service_healthy, required: false}
      pose_source: {condition: service_healthy}
      bt_executor: {condition: service_healthy}

  hand_source:
    <<: *service
    command: gesturebot service hand_source --set loop=true --bus data/secure/bus/hand_source.yaml
    x-gesturebot: {not_in_profiles: [camera]}
    depends_on: &hand_consumers
      <<: *behind_router
      static_classifier: {condition: service_healthy}
      swipe_detector: {condition: service_healthy}
      intent_fuser: {condition: service_healthy}

  # the webcam plays the hand source's part, with its credentials
  hand_camera:
    <<: *service
    command: gesturebot service hand_source --set source=camera --bus data/secure/bus/hand_source.yaml
    profiles: [camera]
    healthcheck: {test: [LIVELINESS, hand_source], interval: 500ms, retries: 3, start_period: 30s}
    depends_on:
      <<: *hand_consumers
      viewer: {condition: service_healthy, required: false}   # a camera without a view still commands

  viewer:
    <<: *service
    command: gesturebot service viewer --bus data/secure/bus/viewer.yaml
    profiles: [camera, view]
    depends_on: *behind_router

  recorder:
    <<: *service
    command: gesturebot service recorder --set "path=recordings/session-{time}.mcap" --bus data/secure/bus/recorder.yaml
    depends_on:
      router: {condition: service_healthy}
    profiles: [record]
