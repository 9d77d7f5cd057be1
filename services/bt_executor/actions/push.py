"""push: slide the object along the table by the distance shown (toward the robot unless the
intent gives a direction dx, dy), with the gripper closed and the hand empty."""
from __future__ import annotations

from py_trees.behaviour import Behaviour

from schemas import Intent

from ..behaviours import Latched, Motion, Run
from ..planner import Planner


def build(intent: Intent, run: Run, plan: Planner) -> Behaviour:
    oid = intent.objects[0]
    distance = intent.params.get("distance", 0.1)
    direction = (intent.params.get("dx", -1.0), intent.params.get("dy", 0.0), 0.0)
    key = f"pushed {oid}"
    return plan.achieve(key, Latched(f"{key}?", run, key), plan.hand_free(run),
                        Motion(f"push {oid}", run, lambda: plan.recipes.push(oid, direction, distance), latch=key))
