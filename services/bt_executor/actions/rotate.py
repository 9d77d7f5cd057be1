"""rotate: turn the object (or what is held) about the vertical by the angle shown; a pointed
object is picked, turned and put back where it was."""
from __future__ import annotations

import math

import py_trees
from py_trees.behaviour import Behaviour

from schemas import Intent

from ..behaviours import Condition, Latched, Motion, Run
from ..planner import Planner


def build(intent: Intent, run: Run, plan: Planner) -> Behaviour:
    angle = intent.params.get("angle", math.pi / 2)
    held = run.world.held()
    oid = intent.objects[0] if intent.objects else held
    key = f"rotated {oid}"
    turn = Motion(f"rotate {oid}", run, lambda: plan.recipes.rotate_held(angle), latch=key)
    rotated = plan.achieve(key, Latched(f"{key}?", run, key), plan.holding(run, oid), turn)
    if oid == held:
        return rotated
    home = plan.home_of(run, oid)
    back = plan.achieve(f"{oid} back", Condition(f"{oid} back?", run, lambda w: w.at(oid, home)),
                        Motion(f"put {oid} back", run, lambda: plan.recipes.place_at(oid, home)))
    return py_trees.composites.Sequence(f"rotate {oid}", memory=True, children=[rotated, back])
