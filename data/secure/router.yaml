# The secure profile's router (gesturebot service router --config data/secure/router.yaml).
# Loopback only: on real machines listen on the host's address, with TLS (docs/reliability.md).
name: router
listen: ["tcp/127.0.0.1:7447"]
users_file: data/secure/users.txt     # DEMO credentials, see data/secure/README.md
policy_file: data/secure/policy.yaml
