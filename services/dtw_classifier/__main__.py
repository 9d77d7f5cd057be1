"""Run dtw_classifier on the bus: `gesturebot service dtw_classifier` or `python -m services.dtw_classifier` (see runtime.service)."""
import sys

from runtime.service import main

from .node import CONFIG, NODE

sys.exit(main(NODE, CONFIG))
