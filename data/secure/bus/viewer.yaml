# viewer in the secure profile: a client of the router, so every message passes its ACL.
# DEMO credentials (data/secure/README.md); never use them outside a test or demo.
mode: client
connect: ["tls/localhost:7447"]
user: viewer
password: demo-viewer-d21c
tls:                 # mutual TLS: made by `gesturebot certs` (data/secure/tls, not in git)
  root_ca_certificate: data/secure/tls/ca.pem
  certificate: data/secure/tls/viewer.pem
  private_key: data/secure/tls/viewer.key
  mutual: true
