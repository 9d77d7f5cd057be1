"""Run hand_source on the bus: `gesturebot service hand_source` or `python -m services.hand_source` (see runtime.service)."""
import sys

from runtime.service import main

from .node import CONFIG, NODE

sys.exit(main(NODE, CONFIG))
