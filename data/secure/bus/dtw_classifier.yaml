# dtw_classifier in the secure profile: a client of the router, so every message passes its ACL.
# DEMO credentials (data/secure/README.md); never use them outside a test or demo.
mode: client
connect: ["tls/localhost:7447"]
user: dtw_classifier
password: demo-dtw-classifier-9d04
tls:                 # mutual TLS: made by `gesturebot certs` (data/secure/tls, not in git)
  root_ca_certificate: data/secure/tls/ca.pem
  certificate: data/secure/tls/dtw_classifier.pem
  private_key: data/secure/tls/dtw_classifier.key
  mutual: true
