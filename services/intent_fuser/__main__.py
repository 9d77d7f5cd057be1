"""Run the intent fuser on the bus: `python -m services.intent_fuser` (see runtime.service)."""
import sys

from runtime.service import main

from .node import CONFIG, NODE

sys.exit(main(NODE, CONFIG))
