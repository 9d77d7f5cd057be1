# The default dataflow: `gesturebot up` (add `--profile record` to record everything to MCAP).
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
    command: gesturebot service hand_source
    depends_on:
      <<: *recorded
      static_classifier: {condition: service_healthy}
      dtw_classifier: {condition: service_healthy}
      intent_fuser: {condition: service_healthy}

  static_classifier:
    <<: *service
    command: gesturebot service static_classifier
    depends_on:
      <<: *recorded

  dtw_classifier:
    <<: *service
    command: gesturebot service dtw_classifier
    depends_on:
      <<: *recorded

  sim_robot:
    <<: *service
    command: gesturebot service sim_robot --clock wall
    environment:
      MUJOCO_GL: egl
    depends_on:
      <<: *recorded
      hand_source: {condition: service_healthy}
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
      dtw_classifier: {condition: service_healthy}

  bt_executor:
    <<: *service
    command: gesturebot service bt_executor
    depends_on:
      <<: *recorded
      intent_fuser: {condition: service_healthy}

  recorder:
    <<: *service
    command: gesturebot service recorder --set "path=recordings/session-{time}.mcap"
    profiles: [record]
