"""Run the behaviour-tree executor on the bus: `python -m services.bt_executor`."""
import sys

from runtime.service import main

from .node import CONFIG, NODE

sys.exit(main(NODE, CONFIG))
