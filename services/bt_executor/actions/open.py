"""open: the drawer pulled open (most of its travel)."""
from __future__ import annotations

from py_trees.behaviour import Behaviour

from schemas import Intent

from ..behaviours import Run
from ..planner import Planner


def build(intent: Intent, run: Run, plan: Planner) -> Behaviour:
    return plan.drawer_state(run, intent.objects[0], opening=True, enough=0.85)
