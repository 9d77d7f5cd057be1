"""``gesturebot service pose_source`` / ``python -m services.pose_source``: sim/state -> scene/objects."""
import sys

from runtime.service import main

from .node import CONFIG, NODE

if __name__ == "__main__":
    sys.exit(main(NODE, CONFIG))
