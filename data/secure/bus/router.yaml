# The router's own bus settings (namespace, lease); listen endpoints come from data/secure/router.yaml.
mode: router
lease_ms: 2000
