# The runner's health watcher (GB_BUS_CONFIG for `gesturebot up -f compose.secure.yaml`).
# A peer that only connects, retrying until the router it starts is up; it listens on nothing.
# DEMO credentials (data/secure/README.md).
mode: peer
connect: ["tls/localhost:7447"]
listen: []
user: runner
password: demo-runner-8f40
tls:                 # mutual TLS: made by `gesturebot certs` (data/secure/tls, not in git)
  root_ca_certificate: data/secure/tls/ca.pem
  certificate: data/secure/tls/runner.pem
  private_key: data/secure/tls/runner.key
  mutual: true
