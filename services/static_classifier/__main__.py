"""Run static_classifier on the bus: `gesturebot service static_classifier` or `python -m services.static_classifier` (see runtime.service)."""
import sys

from runtime.service import main

from .node import CONFIG, NODE

sys.exit(main(NODE, CONFIG))
