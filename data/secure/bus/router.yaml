# The router's own bus settings (namespace, lease); listen endpoints come from data/secure/router.yaml.
mode: router
lease_ms: 2000
tls:                 # mutual TLS: made by `gesturebot certs` (data/secure/tls, not in git)
  root_ca_certificate: data/secure/tls/ca.pem
  certificate: data/secure/tls/router.pem
  private_key: data/secure/tls/router.key
  mutual: true
