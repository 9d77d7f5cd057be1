# bt_executor in the secure profile: a client of the router, so every message passes its ACL.
# DEMO credentials (data/secure/README.md); never use them outside a test or demo.
mode: client
connect: ["tcp/127.0.0.1:7447"]
user: bt_executor
password: demo-bt-executor-c81f
