"""``python -m services.recorder`` / ``gesturebot service recorder --set path=out.mcap``."""
import sys

from runtime.service import main

from .node import CONFIG, NODE

sys.exit(main(NODE, CONFIG))
