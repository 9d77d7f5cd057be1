"""From an intent to a reactive tree: goal conditions first, preconditions expanded into actions
(postcondition - precondition - action), so the tree does only what the world still needs.

    achieve(goal) = Fallback[goal?, Sequence[precondition subtrees..., action]]

Each action's tree is built by its own module (actions/<name>.py) from the shared subtrees here
(holding, hand free, placed, drawer state, container ready); the intent is first checked against the
action's slots (schemas/actions.py: how many objects, which kinds) and the module's own ``check``.
Composites are memoryless (re-checked every tick) within one goal; multi-step tasks (swap, stack,
tidy, pour two) chain their goals in a Sequence with memory so a finished step is not redone
because a later step moved its object on purpose.
"""
from __future__ import annotations

from typing import Optional

import py_trees
from py_trees.behaviour import Behaviour

from schemas import Intent
from schemas.actions import ActionSpec, distribute
from schemas.domain import domain

from .behaviours import Condition, Motion, Run
from .motions import Recipes
from .world import World

Selector = py_trees.composites.Selector
Sequence = py_trees.composites.Sequence


def is_drawer(kind: str) -> bool:
    return domain().kind(kind).drawer is not None


class Infeasible(Exception):
    """The intent cannot be carried out; the message says why."""


class Planner:
    def __init__(self, recipes: Recipes, actions: dict[str, ActionSpec], builders: dict) -> None:
        self.recipes = recipes
        self.actions = actions  # the slots of every action
        self.builders = builders  # action -> its module (build, optional check)

    # ---- feasibility ------------------------------------------------------------------------
    def check(self, intent: Intent, world: World) -> None:
        """Every object there and in reach, each slot filled with a kind it accepts, the target in
        reach, and whatever the action's module checks itself."""
        held = world.held()
        for oid in intent.objects:
            obj = world.get(oid)
            if obj is None and oid != held:
                raise Infeasible(f"the {oid} is not in the scene")
            if obj is not None and not world.reachable(obj.pose.position):
                raise Infeasible(f"the {oid} is out of reach")
        spec = self.actions[intent.action]
        for slot, values in zip(spec.object_slots, distribute(spec, intent.objects, held)):
            if len(values) < slot.needs:
                raise Infeasible(f"{intent.action} needs the {slot.name}"
                                 f"{f' (at least {slot.needs})' if slot.needs > 1 else ''}, got {len(values)}")
            for oid in values:
                obj = world.get(oid)
                if obj is not None and not slot.fits(obj.kind):
                    raise Infeasible(f"cannot {intent.action} the {oid}: a {obj.kind} cannot be the {slot.name}")
        if intent.target_location is not None and not world.reachable(intent.target_location):
            raise Infeasible("the target location is out of reach")
        own_check = getattr(self.builders[intent.action], "check", None)
        if own_check is not None:
            own_check(intent, world)

    # ---- trees --------------------------------------------------------------------------------
    def tree(self, intent: Intent, run: Run) -> Behaviour:
        self.check(intent, run.world)
        body = self.builders[intent.action].build(intent, run, self)
        present = Condition("objects present", run, lambda w: all(w.get(o) is not None or w.held() == o
                                                                   for o in intent.objects))
        return Sequence(f"{intent.action} {' '.join(intent.objects)}".strip(), memory=False,
                        children=[present, body])

    def achieve(self, name: str, goal: Behaviour, *steps: Behaviour) -> Behaviour:
        return Selector(name, memory=False, children=[goal, Sequence(f"do {name}", memory=False, children=list(steps))])

    def hand_free(self, run: Run, keep: Optional[str] = None, side: bool = False) -> Behaviour:
        """The gripper is empty (or holds ``keep``, from the side if ``side``); else put down what
        it holds nearby."""
        world = run.world

        def free(w: World) -> bool:
            held = w.held()
            return held is None or (held == keep and (not side or self.recipes.side_held.get(keep, False)))

        def place_held():
            held = world.held()
            spot = world.free_spot(footprint=0.5 * max(world.get(held).size[:2]), near=self.home_of(run, held))
            return self.recipes.place_at(held, spot or self.home_of(run, held))

        return self.achieve("hand free", Condition("hand empty", run, free), Motion("put down held object", run, place_held))

    def holding(self, run: Run, oid: str, side: bool = False) -> Behaviour:
        """Holding ``oid``: free the hand, clear what is on top of it, open its drawer, pick it."""
        def clear_top():
            top = run.world.above(oid)[0]
            return self.recipes.pick(top) + self.recipes.place_at(top, self.spot(run, top))

        clear = self.achieve(f"{oid} clear", Condition(f"nothing on {oid}", run, lambda w: not w.above(oid)),
                             self.hand_free(run), Motion(f"unstack from {oid}", run, clear_top))
        # holding it the wrong way counts as not holding it: put it down and take it again
        steps = [self.hand_free(run, keep=oid, side=side), clear]
        container = self.container_of(run, oid)
        if container is not None and is_drawer(run.world.get(container).kind):
            steps.append(self.drawer_state(run, container, opening=True))
            steps.append(self.hand_free(run, keep=oid, side=side))
        steps.append(Motion(f"pick {oid}", run, lambda: self.recipes.pick(oid, side=side), watch=(oid,)))
        grip = "side-" if side else ""
        held = Condition(f"holding {oid}{' from the side' if side else ''}?", run,
                         lambda w: w.held() == oid and (not side or self.recipes.side_held.get(oid, False)))
        return self.achieve(f"{grip}holding {oid}", held, *steps)

    def drawer_state(self, run: Run, did: str, opening: bool, enough: float = 0.6) -> Behaviour:
        """The drawer open (at least ``enough``: room to put something in) or shut."""
        verb = "open" if opening else "close"
        fraction = 0.97 if opening else -0.02  # a little past closed, so it shuts fully
        slide = Motion(f"{verb} {did}", run, lambda: self.recipes.slide_drawer(did, fraction), let_go_first=True)
        reached = (lambda w: w.is_open(did, enough)) if opening else (lambda w: w.is_closed(did))
        goal = Condition(f"{did} {verb}ed?", run, lambda w: reached(w) and not slide.holding_on)
        return self.achieve(f"{did} {verb}", goal, self.hand_free(run), slide)

    def container_ready(self, run: Run, cid: str, for_object: str) -> Behaviour:
        if is_drawer(run.world.get(cid).kind):
            return self.drawer_state(run, cid, opening=True)

        def clear_container():
            occupant = [o for o in run.world.contents(cid) if o != for_object][0]
            return self.recipes.pick(occupant) + self.recipes.place_at(occupant, self.spot(run, occupant))

        free = Condition(f"{cid} free?", run, lambda w: not [o for o in w.contents(cid) if o != for_object])
        return self.achieve(f"{cid} free", free, self.hand_free(run), Motion(f"empty {cid}", run, clear_container))

    def placed(self, run: Run, oid: str, xy, name: Optional[str] = None) -> Behaviour:
        place = Motion(f"place {oid}", run, lambda: self.recipes.place_at(oid, xy))
        return self.achieve(name or f"{oid} at {xy[0]:.2f},{xy[1]:.2f}",
                            Condition(f"{oid} there?", run, lambda w: w.at(oid, xy)), *self.carry(run, oid, place))

    def carry(self, run: Run, oid: str, motion: Motion) -> list[Behaviour]:
        """Hold ``oid``, then run ``motion``, which lets go of it: once it has, being empty-handed
        is progress, not a reason to pick the object up again before the scene shows it arrived."""
        released = Condition(f"{oid} let go?", run, lambda w: motion.released)
        return [Selector(f"carrying {oid}", memory=False, children=[released, self.holding(run, oid)]), motion]

    # ---- helpers -------------------------------------------------------------------------------
    def home_of(self, run: Run, oid: str):
        """Where ``oid`` was when the intent arrived (remembered per run)."""
        if oid not in run.homes:
            obj = run.world.get(oid)
            where = obj.pose.position if obj is not None else run.world.robot.ee_pose.position
            run.homes[oid] = (where[0], where[1])
        return run.homes[oid]

    def spot(self, run: Run, oid: str, near=None):
        obj = run.world.get(oid)
        footprint = 0.5 * max(obj.size[:2]) if obj else 0.05
        near = near or self.home_of(run, oid)
        return run.world.free_spot(footprint, near=near, exclude=(oid,)) or near

    def container_of(self, run: Run, oid: str) -> Optional[str]:
        obj = run.world.get(oid)
        return obj.state.inside if obj is not None else None
