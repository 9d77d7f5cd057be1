"""stack: each pointed object on the one pointed before it, in order."""
from __future__ import annotations

import py_trees
from py_trees.behaviour import Behaviour

from schemas import Intent

from ..behaviours import Condition, Motion, Run
from ..planner import Planner


def build(intent: Intent, run: Run, plan: Planner) -> Behaviour:
    objs = intent.objects
    steps = []
    for base, oid in zip(objs, objs[1:]):
        stack = Motion(f"stack {oid} on {base}", run, lambda o=oid, b=base: plan.recipes.place_on(o, b),
                       watch=(base,))
        steps.append(plan.achieve(f"{oid} on {base}", Condition(f"{oid} on {base}?", run,
                                                                 lambda w, o=oid, b=base: w.on_top_of(o, b)),
                                  *plan.carry(run, oid, stack)))
    return py_trees.composites.Sequence("stack", memory=True, children=steps)
