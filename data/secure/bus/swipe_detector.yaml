# swipe_detector in the secure profile: a client of the router, so every message passes its ACL.
# DEMO credentials (data/secure/README.md); never use them outside a test or demo.
mode: client
connect: ["tls/localhost:7447"]
user: swipe_detector
password: demo-swipe-detector-9d04
tls:                 # mutual TLS: made by `gesturebot certs` (data/secure/tls, not in git)
  root_ca_certificate: data/secure/tls/ca.pem
  certificate: data/secure/tls/swipe_detector.pem
  private_key: data/secure/tls/swipe_detector.key
  mutual: true
