"""recorder: everything on the bus to MCAP (see node.py)."""
