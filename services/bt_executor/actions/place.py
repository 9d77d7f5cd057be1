"""place: put what is held down at the pointed table point (or where the gripper is)."""
from __future__ import annotations

from py_trees.behaviour import Behaviour

from schemas import Intent

from ..behaviours import Run
from ..planner import Infeasible, Planner
from ..world import World


def check(intent: Intent, world: World) -> None:
    if world.held() is None:
        raise Infeasible("nothing is held to place")


def build(intent: Intent, run: Run, plan: Planner) -> Behaviour:
    held = run.world.held()
    loc = intent.target_location or run.world.robot.ee_pose.position
    return plan.placed(run, held, loc, name=f"place {held}")
