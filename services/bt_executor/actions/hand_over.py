"""hand_over: bring the object (what is held, or the one pointed at, picked first) to the user's
open palm and let go when the user takes it.

The object is carried over the palm's current position (the user's hand as the executor last saw
it, in the world) and lowered until its bottom is ``GAP`` above the palm; the robot holds it there
until the hand closes (grab strength at least ``TAKEN``), or, with the hand still held out, for
``WAIT_S`` (a hand tracker that reports no grab); then it opens the gripper and rises. If the hand
is withdrawn before that, the robot keeps the object and the intent fails, saying so.
"""
from __future__ import annotations

import py_trees
from py_trees.behaviour import Behaviour
from py_trees.common import Status

from schemas import Intent

from ..behaviours import Latched, Motion, Run
from ..planner import Infeasible, Planner
from ..world import World

GAP = 0.04  # m between the palm and the object's bottom while offered
TAKEN = 0.8  # grab strength at which the user has taken it
WAIT_S = 4.0  # held out this long with no grab: let go into the open palm


def check(intent: Intent, world: World) -> None:
    hand = world.user_hand
    if hand is None:
        raise Infeasible("no hand held out to hand over to")
    if not world.reachable(hand.palm):
        raise Infeasible(f"the hand at ({hand.palm[0]:.2f}, {hand.palm[1]:.2f}) is out of reach: hold it over the table")


class Offered(py_trees.behaviour.Behaviour):
    """RUNNING while the object is held out over the palm; SUCCESS once the user takes it (or
    after WAIT_S with the hand still there); FAILURE when the hand is withdrawn."""

    def __init__(self, name: str, run: Run, oid: str) -> None:
        super().__init__(name)
        self.run, self.oid = run, oid
        self.since = 0.0

    def initialise(self) -> None:
        self.since = self.run.world.stamp

    def update(self) -> Status:
        world = self.run.world
        hand = world.user_hand
        if hand is None:
            self.run.reason = f"the hand was withdrawn: still holding the {self.oid}"
            return Status.FAILURE
        return Status.SUCCESS if hand.grab >= TAKEN or world.stamp - self.since >= WAIT_S else Status.RUNNING


def build(intent: Intent, run: Run, plan: Planner) -> Behaviour:
    oid = intent.objects[0] if intent.objects else run.world.held()
    where: dict = {}

    def over_palm(world: World):
        palm = (world.user_hand or world.last_hand).palm
        return palm[0], palm[1], palm[2] + GAP

    key = f"{oid} at the hand"
    bring = Motion(f"bring {oid} to the hand", run, lambda: plan.recipes.carry_to(oid, over_palm, where), latch=key)
    return py_trees.composites.Sequence(f"hand over {oid}", memory=True, children=[
        plan.achieve(key, Latched(f"{key}?", run, key), plan.holding(run, oid), bring),
        Offered(f"{oid} taken?", run, oid),
        Motion(f"let go of {oid}", run, lambda: plan.recipes.let_go(where))])
