# The secure profile's router (gesturebot service router --config data/secure/router.yaml).
# listen defaults to tcp/127.0.0.1:<bus port> (7447, or $GB_PORT): loopback only. On real machines
# listen on the host's address with TLS (docs/reliability.md, "Deploying on real machines").
name: router
users_file: data/secure/users.txt     # DEMO credentials, see data/secure/README.md
policy_file: data/secure/policy.yaml
