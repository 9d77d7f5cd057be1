# bt_executor in the secure profile: a client of the router, so every message passes its ACL.
# DEMO credentials (data/secure/README.md); never use them outside a test or demo.
mode: client
connect: ["tls/localhost:7447"]
user: bt_executor
password: demo-bt-executor-c81f
tls:                 # mutual TLS: made by `gesturebot certs` (data/secure/tls, not in git)
  root_ca_certificate: data/secure/tls/ca.pem
  certificate: data/secure/tls/bt_executor.pem
  private_key: data/secure/tls/bt_executor.key
  mutual: true
