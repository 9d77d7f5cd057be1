"""router: a Zenoh router with authentication and access control (see node.py)."""
