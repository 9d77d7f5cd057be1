# intent_fuser in the secure profile: a client of the router, so every message passes its ACL.
# DEMO credentials (data/secure/README.md); never use them outside a test or demo.
mode: client
connect: ["tls/localhost:7447"]
user: intent_fuser
password: demo-intent-fuser-2b6e
tls:                 # mutual TLS: made by `gesturebot certs` (data/secure/tls, not in git)
  root_ca_certificate: data/secure/tls/ca.pem
  certificate: data/secure/tls/intent_fuser.pem
  private_key: data/secure/tls/intent_fuser.key
  mutual: true
