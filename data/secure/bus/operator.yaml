# the operator station's stop key (`GB_BUS_CONFIG=data/secure/bus/operator.yaml gesturebot stop`): a client of the router, so every message passes its ACL.
# DEMO credentials (data/secure/README.md); never use them outside a test or demo.
mode: client
connect: ["tls/localhost:7447"]
user: operator
password: demo-operator-3c19
tls:                 # mutual TLS: made by `gesturebot certs` (data/secure/tls, not in git)
  root_ca_certificate: data/secure/tls/ca.pem
  certificate: data/secure/tls/operator.pem
  private_key: data/secure/tls/operator.key
  mutual: true
