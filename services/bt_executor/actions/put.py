"""put: the object inside the container (the container opened or emptied first)."""
from __future__ import annotations

from py_trees.behaviour import Behaviour

from schemas import Intent

from ..behaviours import Condition, Motion, Run
from ..planner import Planner


def build(intent: Intent, run: Run, plan: Planner) -> Behaviour:
    oid, cid = intent.objects[0], intent.objects[-1]
    put = Motion(f"put {oid} into {cid}", run, lambda: plan.recipes.put_into(oid, cid), watch=(cid,))
    return plan.achieve(f"{oid} in {cid}", Condition(f"{oid} in {cid}?", run, lambda w: w.inside(oid, cid)),
                        plan.container_ready(run, cid, oid), *plan.carry(run, oid, put))
