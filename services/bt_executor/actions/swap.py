"""swap: two objects trade places (the first parked aside meanwhile)."""
from __future__ import annotations

import py_trees
from py_trees.behaviour import Behaviour

from schemas import Intent

from ..behaviours import Condition, Run
from ..planner import Planner


def build(intent: Intent, run: Run, plan: Planner) -> Behaviour:
    a, b = intent.objects[:2]
    pa, pb = plan.home_of(run, a), plan.home_of(run, b)
    park = plan.spot(run, a, near=(0.5 * (pa[0] + pb[0]) - 0.1, 0.5 * (pa[1] + pb[1])))
    done = Condition("swapped?", run, lambda w: w.at(a, pb) and w.at(b, pa))
    steps = py_trees.composites.Sequence("swap steps", memory=True, children=[
        plan.placed(run, a, park, name=f"park {a}"),
        plan.placed(run, b, pa, name=f"{b} to {a}'s place"),
        plan.placed(run, a, pb, name=f"{a} to {b}'s place")])
    return py_trees.composites.Selector(f"swap {a} {b}", memory=False, children=[done, steps])
