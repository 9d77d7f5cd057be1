# The runner's health watcher (GB_BUS_CONFIG for `gesturebot up -f compose.secure.yaml`).
# A peer that only connects, retrying until the router it starts is up; it listens on nothing.
# DEMO credentials (data/secure/README.md).
mode: peer
connect: ["tcp/127.0.0.1:7447"]
listen: []
user: runner
password: demo-runner-8f40
