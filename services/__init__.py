"""One folder per service: node.py (pure logic), __main__.py (Zenoh adapter), README.md."""
