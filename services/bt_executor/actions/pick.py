"""pick: the object held up (the hand freed, what is on it cleared, its drawer opened first);
from the side when the intent asks (to pour it later)."""
from __future__ import annotations

from py_trees.behaviour import Behaviour

from schemas import Intent

from ..behaviours import Condition, Motion, Run
from ..planner import Planner


def build(intent: Intent, run: Run, plan: Planner) -> Behaviour:
    oid = intent.objects[0]
    lifted = Condition(f"{oid} held up?", run, lambda w: w.held() == oid and w.lifted(oid))
    return plan.achieve(f"pick {oid}", lifted, plan.holding(run, oid, side=intent.side_grasp),
                        Motion(f"lift {oid}", run, lambda: plan.recipes.lift(oid)))
