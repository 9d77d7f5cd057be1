"""``python -m services.router`` / ``gesturebot service router --config data/secure/router.yaml``."""
import sys

from runtime.service import main

from .node import CONFIG, NODE

sys.exit(main(NODE, CONFIG))
