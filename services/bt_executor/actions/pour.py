"""pour: each source, grasped from the side, tilted over the container by the angle shown (the
container's axis below horizontal); with several sources, each set down out of the way of the
next one's side approach."""
from __future__ import annotations

import math

import py_trees
from py_trees.behaviour import Behaviour

from schemas import Intent

from ..behaviours import Latched, Motion, Run
from ..planner import Planner

MAX_ANGLE = math.radians(80)


def build(intent: Intent, run: Run, plan: Planner) -> Behaviour:
    *sources, cid = intent.objects
    # the pouring angle is the container axis below horizontal: tilt = 90 deg + angle
    angle = math.pi / 2 + min(max(intent.params.get("angle", 0.45), 0.0), MAX_ANGLE)
    steps = []
    for oid in sources:
        key = f"poured {oid}"
        steps.append(plan.achieve(key, Latched(f"{key}?", run, key), plan.holding(run, oid, side=True),
                                  Motion(f"pour {oid} into {cid}", run, lambda o=oid: plan.recipes.pour(o, cid, angle),
                                         latch=key, watch=(cid,))))
        if len(sources) > 1:
            # set it down out of the way of the side approach (from -y) to the ones still to pour
            later = [plan.home_of(run, o) for o in sources[sources.index(oid) + 1:]]
            corridor = [((x, y - d), 0.06) for x, y in later for d in (0.06, 0.12, 0.18, 0.24)]
            obj = run.world.get(oid)
            spot = run.world.free_spot(0.5 * max(obj.size[:2]), near=plan.home_of(run, oid),
                                       exclude=(oid,), avoid=corridor) or plan.home_of(run, oid)
            steps.append(plan.placed(run, oid, spot, name=f"set {oid} down"))
    return py_trees.composites.Sequence("pour", memory=True, children=steps)
