"""``python -m services.viewer`` / ``gesturebot service viewer [--set web_port=9090]``."""
import sys

from runtime.service import main

from .node import CONFIG, NODE

sys.exit(main(NODE, CONFIG))
