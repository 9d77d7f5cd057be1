# pose_source in the secure profile: a client of the router, so every message passes its ACL.
# DEMO credentials (data/secure/README.md); never use them outside a test or demo.
mode: client
connect: ["tls/localhost:7447"]
user: pose_source
password: demo-pose-source-0a5d
tls:                 # mutual TLS: made by `gesturebot certs` (data/secure/tls, not in git)
  root_ca_certificate: data/secure/tls/ca.pem
  certificate: data/secure/tls/pose_source.pem
  private_key: data/secure/tls/pose_source.key
  mutual: true
