"""move: the gripper moved by the swipe's displacement (dx, dy, dz in the world, m)."""
from __future__ import annotations

from py_trees.behaviour import Behaviour

from schemas import Intent

from ..behaviours import Latched, Motion, Run
from ..planner import Planner


def build(intent: Intent, run: Run, plan: Planner) -> Behaviour:
    delta = (intent.params.get("dx", 0.0), intent.params.get("dy", 0.0), intent.params.get("dz", 0.0))
    return plan.achieve("moved", Latched("moved?", run, "moved"),
                        Motion("move gripper", run, lambda: plan.recipes.move_by(delta), latch="moved"))
