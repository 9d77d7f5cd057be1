# The default dataflow: `gesturebot up` (add `--profile record` to record everything to MCAP).
# The simulated operator loops its script, so the bus has traffic until Ctrl-C (`gesturebot echo`,
# a viewer opened later). `--profile camera`: a person in front of a webcam instead of the simulated
# operator, and the live viewer (`--set device=1`, `--set path=VIDEO` or a stream URL; see
# services/hand_source/README.md).
# Docker Compose field names; see docs/dataflow.md for what the runner supports.
# Authenticated, access-controlled variant (every service a client of one router): compose.secure.yaml.
# Start order is consumers first, sources next, the simulator (the run's clock) last
# (depends_on ... service_healthy): no source publishes before its consumers listen, and every
# sim-clocked source sees the clock from its first tick, so `gesturebot replay --check` can
# regenerate the run. Ctrl-C stops in the reverse order (the clock first, the recorder last), so
# a recording holds every output of every recorded input.
name: gesturebot

x-gesturebot:
  backoff_factor: 2
  backoff_max: 10s

x-service: &service
  restart: on-failure
  deploy:
    restart_policy: {delay: 100ms, max_attempts: 10, window: 10s}
  healthcheck: {interval: 500ms, retries: 3, start_period: 30s}
  stop_grace_period: 10s

x-recorded: &recorded
  recorder: {condition: service_healthy, required: false}

services:
  hand_source:
    <<: *service
    command: gesturebot service hand_source --set loop=true
    x-gesturebot: {not_in_profiles: [camera]}     # the camera takes its place
    depends_on: &hand_consumers
      <<: *recorded
      static_classifier: {condition: service_healthy}
      swipe_detector: {condition: service_healthy}
      intent_fuser: {condition: service_healthy}

  # hands from a webcam (first one by default), a video file or a stream URL, on the sim's clock
  hand_camera:
    <<: *service
    command: gesturebot service hand_source --set source=camera
    profiles: [camera]
    healthcheck: {test: [LIVELINESS, hand_source], interval: 500ms, retries: 3, start_period: 30s}
    depends_on:
      <<: *hand_consumers
      viewer: {condition: service_healthy, required: false}   # a camera without a view still commands

  static_classifier:
    <<: *service
    command: gesturebot service static_classifier
    depends_on:
      <<: *recorded

  swipe_detector:
    <<: *service
    command: gesturebot service swipe_detector
    depends_on:
      <<: *recorded

  sim_robot:
    <<: *service
    command: gesturebot service sim_robot --clock wall
    environment:
      MUJOCO_GL: egl
    depends_on:
      <<: *recorded
      hand_source: {condition: service_healthy, required: false}
      hand_camera: {condition: service_healthy, required: false}
      pose_source: {condition: service_healthy}
      bt_executor: {condition: service_healthy}

  pose_source:
    <<: *service
    command: gesturebot service pose_source
    depends_on:
      <<: *recorded
      intent_fuser: {condition: service_healthy}
      bt_executor: {condition: service_healthy}

  intent_fuser:
    <<: *service
    command: gesturebot service intent_fuser
    depends_on:
      <<: *recorded
      static_classifier: {condition: service_healthy}
      swipe_detector: {condition: service_healthy}

  bt_executor:
    <<: *service
    command: gesturebot service bt_executor
    depends_on:
      <<: *recorded
      intent_fuser: {condition: service_healthy}

  # the live 3-D view, gesture probabilities, sentence, plan and the camera image (http://127.0.0.1:9090)
  viewer:
    <<: *service
    command: gesturebot service viewer
    profiles: [camera, view]
    depends_on:
      <<: *recorded

  recorder:
    <<: *service
    command: gesturebot service recorder --set "path=recordings/session-{time}.mcap"
    profiles: [record]
