"""Run swipe_detector on the bus: `gesturebot service swipe_detector` or `python -m services.swipe_detector` (see runtime.service)."""
import sys

from runtime.service import main

from .node import CONFIG, NODE

sys.exit(main(NODE, CONFIG))
