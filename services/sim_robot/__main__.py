"""``gesturebot service sim_robot`` / ``python -m services.sim_robot``.

sim_robot is the clock of a simulated run, so it ticks on the wall clock (its ``default_clock``);
``--set speed=4`` runs 4x faster than real time, ``--set speed=max`` as fast as the CPU allows
(each tick advances ``max_chunk_s`` of sim time; raise ``--tick-hz`` so ticks come back to back).
Beside the node runs its stop guard (adapter.py, stop_guard.py).
"""
import sys

from runtime.service import main

from .adapter import attach
from .node import CONFIG, NODE

if __name__ == "__main__":
    sys.exit(main(NODE, CONFIG, attach=attach))
