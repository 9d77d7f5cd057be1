"""tidy: line the pointed objects up side by side along the tidy row, each to the nearest free
slot (an object already there stays)."""
from __future__ import annotations

import math

import py_trees
from py_trees.behaviour import Behaviour

from schemas import Intent

from ..behaviours import Run
from ..planner import Planner

ROW = (0.40, -0.30, 0.12)  # x of the first slot, y of the row, spacing (m)


def build(intent: Intent, run: Run, plan: Planner) -> Behaviour:
    world = run.world
    x0, y, spacing = ROW
    objs = list(intent.objects)
    footprint = max(0.5 * max(world.get(o).size[:2]) for o in objs)
    slots = [world.free_spot(footprint, near=(x0 + i * spacing, y), exclude=objs) or (x0 + i * spacing, y)
             for i in range(len(objs))]
    pairs = sorted(((math.dist(world.position(o)[:2], s), o, i) for o in objs for i, s in enumerate(slots)))
    assigned: dict[str, tuple] = {}
    taken: set[int] = set()
    for _, oid, i in pairs:
        if oid not in assigned and i not in taken:
            assigned[oid], _ = slots[i], taken.add(i)
    steps = [plan.placed(run, oid, assigned[oid], name=f"tidy {oid}") for oid in objs]
    return py_trees.composites.Sequence("tidy", memory=True, children=steps)
