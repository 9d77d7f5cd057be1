"""From an intent to a reactive tree: goal conditions first, preconditions expanded into actions
(postcondition - precondition - action), so the tree does only what the world still needs.

    achieve(goal) = Fallback[goal?, Sequence[precondition subtrees..., action]]

Composites are memoryless (re-checked every tick) within one goal; multi-step tasks (swap, stack,
tidy, pour two) chain their goals in a Sequence with memory so a finished step is not redone
because a later step moved its object on purpose.
"""
from __future__ import annotations

import math
from typing import Optional

import py_trees
from py_trees.behaviour import Behaviour

from schemas import Intent
from schemas.domain import kinds_where

from .behaviours import Condition, Latched, Motion, Run
from .motions import Recipes
from .world import World

Selector = py_trees.composites.Selector
Sequence = py_trees.composites.Sequence


class Infeasible(Exception):
    """The intent cannot be carried out; the message says why."""


class Planner:
    def __init__(self, recipes: Recipes, tidy_row: tuple[float, float, float] = (0.40, -0.30, 0.12)) -> None:
        self.recipes = recipes
        self.tidy_row = tidy_row  # x of the first slot, y of the row, spacing (m)

    # ---- feasibility ------------------------------------------------------------------------
    def check(self, intent: Intent, world: World) -> None:
        held = world.held()
        for oid in intent.objects:
            obj = world.get(oid)
            if obj is None and oid != held:
                raise Infeasible(f"the {oid} is not in the scene")
            if obj is not None and not world.reachable(obj.pose.position):
                raise Infeasible(f"the {oid} is out of reach")
        kinds = [world.get(o).kind if world.get(o) else "held" for o in intent.objects]
        a, objs = intent.action, intent.objects
        need = {"pick": 1, "put": 2, "pour": 2, "swap": 2, "open": 1, "close": 1, "push": 1, "stack": 2, "tidy": 1}
        if len(objs) < need.get(a, 0):
            raise Infeasible(f"{a} needs {need[a]} object(s), got {len(objs)}")
        if a in ("pick", "swap", "push", "stack", "tidy", "rotate", "pour") and any(k in kinds_where(fixed=True) for k in kinds[:1 if a == "pour" else None]):
            raise Infeasible(f"cannot {a} the drawer")
        if a == "put" and kinds[-1] not in kinds_where(container=True):
            raise Infeasible(f"cannot put into the {objs[-1]}: it is not a container")
        if a in ("open", "close") and kinds[0] not in kinds_where(drawer=True):
            raise Infeasible(f"cannot {a} the {objs[0]}: only drawers open")
        if a == "place" and held is None:
            raise Infeasible("nothing is held to place")
        if a in ("rotate", "place", "pour") and not objs and held is None:
            raise Infeasible(f"{a} needs an object or something held")
        if intent.target_location is not None and not world.reachable(intent.target_location):
            raise Infeasible("the target location is out of reach")

    # ---- trees --------------------------------------------------------------------------------
    def tree(self, intent: Intent, run: Run) -> Behaviour:
        self.check(intent, run.world)
        build = getattr(self, f"_{intent.action}", None)
        if build is None:
            raise Infeasible(f"no behaviour for action {intent.action!r}")
        body = build(intent, run)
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
            spot = world.free_spot(footprint=0.5 * max(world.get(held).size[:2]), near=self._home_of(run, held))
            return self.recipes.place_at(held, spot or self._home_of(run, held))

        return self.achieve("hand free", Condition("hand empty", run, free), Motion("put down held object", run, place_held))

    def holding(self, run: Run, oid: str, side: bool = False) -> Behaviour:
        """Holding ``oid``: free the hand, clear what is on top of it, open its drawer, pick it."""
        def clear_top():
            top = run.world.above(oid)[0]
            return self.recipes.pick(top) + self.recipes.place_at(top, self._spot(run, top))

        clear = self.achieve(f"{oid} clear", Condition(f"nothing on {oid}", run, lambda w: not w.above(oid)),
                             self.hand_free(run), Motion(f"unstack from {oid}", run, clear_top))
        # holding it the wrong way counts as not holding it: put it down and take it again
        steps = [self.hand_free(run, keep=oid, side=side), clear]
        container = self._container_of(run, oid)
        if container is not None and run.world.get(container).kind == "drawer":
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
        kind = run.world.get(cid).kind
        if kind == "drawer":
            return self.drawer_state(run, cid, opening=True)

        def clear_container():
            occupant = [o for o in run.world.contents(cid) if o != for_object][0]
            return self.recipes.pick(occupant) + self.recipes.place_at(occupant, self._spot(run, occupant))

        free = Condition(f"{cid} free?", run, lambda w: not [o for o in w.contents(cid) if o != for_object])
        return self.achieve(f"{cid} free", free, self.hand_free(run), Motion(f"empty {cid}", run, clear_container))

    def placed(self, run: Run, oid: str, xy, name: Optional[str] = None) -> Behaviour:
        place = Motion(f"place {oid}", run, lambda: self.recipes.place_at(oid, xy))
        return self.achieve(name or f"{oid} at {xy[0]:.2f},{xy[1]:.2f}",
                            Condition(f"{oid} there?", run, lambda w: w.at(oid, xy)), *self.carry(run, oid, place))

    # ---- one builder per action -----------------------------------------------------------------
    def _pick(self, intent: Intent, run: Run) -> Behaviour:
        oid = intent.objects[0]
        lifted = Condition(f"{oid} held up?", run, lambda w: w.held() == oid and w.lifted(oid))
        side = intent.params.get("side_grasp", 0.0) > 0.5
        return self.achieve(f"pick {oid}", lifted, self.holding(run, oid, side=side),
                            Motion(f"lift {oid}", run, lambda: self.recipes.lift(oid)))

    def _place(self, intent: Intent, run: Run) -> Behaviour:
        held = run.world.held()
        loc = intent.target_location or run.world.robot.ee_pose.position
        return self.placed(run, held, loc, name=f"place {held}")

    def _put(self, intent: Intent, run: Run) -> Behaviour:
        return self._put_into(run, intent.objects[0], intent.objects[-1])

    def _put_into(self, run: Run, oid: str, cid: str) -> Behaviour:
        put = Motion(f"put {oid} into {cid}", run, lambda: self.recipes.put_into(oid, cid), watch=(cid,))
        return self.achieve(f"{oid} in {cid}", Condition(f"{oid} in {cid}?", run, lambda w: w.inside(oid, cid)),
                            self.container_ready(run, cid, oid), *self.carry(run, oid, put))

    def carry(self, run: Run, oid: str, motion: Motion) -> list[Behaviour]:
        """Hold ``oid``, then run ``motion``, which lets go of it: once it has, being empty-handed
        is progress, not a reason to pick the object up again before the scene shows it arrived."""
        released = Condition(f"{oid} let go?", run, lambda w: motion.released)
        return [Selector(f"carrying {oid}", memory=False, children=[released, self.holding(run, oid)]), motion]

    def _pour(self, intent: Intent, run: Run) -> Behaviour:
        *sources, cid = intent.objects
        # the pouring angle is the container axis below horizontal: tilt = 90 deg + angle
        angle = math.pi / 2 + min(max(intent.params.get("angle", 0.45), 0.0), math.radians(80))
        steps = []
        for oid in sources:
            key = f"poured {oid}"
            steps.append(self.achieve(key, Latched(f"{key}?", run, key), self.holding(run, oid, side=True),
                                      Motion(f"pour {oid} into {cid}", run, lambda o=oid: self.recipes.pour(o, cid, angle),
                                             latch=key, watch=(cid,))))
            if len(sources) > 1:
                # set it down out of the way of the side approach (from -y) to the ones still to pour
                later = [self._home_of(run, o) for o in sources[sources.index(oid) + 1:]]
                corridor = [((x, y - d), 0.06) for x, y in later for d in (0.06, 0.12, 0.18, 0.24)]
                obj = run.world.get(oid)
                spot = run.world.free_spot(0.5 * max(obj.size[:2]), near=self._home_of(run, oid),
                                           exclude=(oid,), avoid=corridor) or self._home_of(run, oid)
                steps.append(self.placed(run, oid, spot, name=f"set {oid} down"))
        return Sequence("pour", memory=True, children=steps)

    def _rotate(self, intent: Intent, run: Run) -> Behaviour:
        angle = intent.params.get("angle", math.pi / 2)
        held = run.world.held()
        oid = intent.objects[0] if intent.objects else held
        key = f"rotated {oid}"
        turn = Motion(f"rotate {oid}", run, lambda: self.recipes.rotate_held(angle), latch=key)
        rotated = self.achieve(key, Latched(f"{key}?", run, key), self.holding(run, oid), turn)
        if oid == held:
            return rotated
        home = self._home_of(run, oid)
        back = self.achieve(f"{oid} back", Condition(f"{oid} back?", run, lambda w: w.at(oid, home)),
                            Motion(f"put {oid} back", run, lambda: self.recipes.place_at(oid, home)))
        return Sequence(f"rotate {oid}", memory=True, children=[rotated, back])

    def _swap(self, intent: Intent, run: Run) -> Behaviour:
        a, b = intent.objects[:2]
        pa, pb = self._home_of(run, a), self._home_of(run, b)
        park = self._spot(run, a, near=(0.5 * (pa[0] + pb[0]) - 0.1, 0.5 * (pa[1] + pb[1])))
        done = Condition("swapped?", run, lambda w: w.at(a, pb) and w.at(b, pa))
        steps = Sequence("swap steps", memory=True, children=[
            self.placed(run, a, park, name=f"park {a}"),
            self.placed(run, b, pa, name=f"{b} to {a}'s place"),
            self.placed(run, a, pb, name=f"{a} to {b}'s place")])
        return Selector(f"swap {a} {b}", memory=False, children=[done, steps])

    def _open(self, intent: Intent, run: Run) -> Behaviour:
        return self.drawer_state(run, intent.objects[0], opening=True, enough=0.85)

    def _close(self, intent: Intent, run: Run) -> Behaviour:
        return self.drawer_state(run, intent.objects[0], opening=False)

    def _push(self, intent: Intent, run: Run) -> Behaviour:
        oid = intent.objects[0]
        distance = intent.params.get("distance", 0.1)
        direction = (intent.params.get("dx", -1.0), intent.params.get("dy", 0.0), 0.0)
        key = f"pushed {oid}"
        return self.achieve(key, Latched(f"{key}?", run, key), self.hand_free(run),
                            Motion(f"push {oid}", run, lambda: self.recipes.push(oid, direction, distance), latch=key))

    def _move(self, intent: Intent, run: Run) -> Behaviour:
        delta = (intent.params.get("dx", 0.0), intent.params.get("dy", 0.0), intent.params.get("dz", 0.0))
        return self.achieve("moved", Latched("moved?", run, "moved"),
                            Motion("move gripper", run, lambda: self.recipes.move_by(delta), latch="moved"))

    def _stack(self, intent: Intent, run: Run) -> Behaviour:
        objs = intent.objects
        steps = []
        for base, oid in zip(objs, objs[1:]):
            stack = Motion(f"stack {oid} on {base}", run, lambda o=oid, b=base: self.recipes.place_on(o, b),
                           watch=(base,))
            steps.append(self.achieve(f"{oid} on {base}", Condition(f"{oid} on {base}?", run,
                                                                     lambda w, o=oid, b=base: w.on_top_of(o, b)),
                                      *self.carry(run, oid, stack)))
        return Sequence("stack", memory=True, children=steps)

    def _tidy(self, intent: Intent, run: Run) -> Behaviour:
        """Line the pointed objects up side by side along the tidy row, each to the nearest free
        slot (an object already there stays)."""
        world = run.world
        x0, y, spacing = self.tidy_row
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
        steps = [self.placed(run, oid, assigned[oid], name=f"tidy {oid}") for oid in objs]
        return Sequence("tidy", memory=True, children=steps)

    # ---- helpers -------------------------------------------------------------------------------
    def _home_of(self, run: Run, oid: str):
        """Where ``oid`` was when the intent arrived (remembered per run)."""
        if oid not in run.homes:
            obj = run.world.get(oid)
            where = obj.pose.position if obj is not None else run.world.robot.ee_pose.position
            run.homes[oid] = (where[0], where[1])
        return run.homes[oid]

    def _spot(self, run: Run, oid: str, near=None):
        obj = run.world.get(oid)
        footprint = 0.5 * max(obj.size[:2]) if obj else 0.05
        near = near or self._home_of(run, oid)
        return run.world.free_spot(footprint, near=near, exclude=(oid,)) or near

    def _container_of(self, run: Run, oid: str) -> Optional[str]:
        obj = run.world.get(oid)
        return obj.state.inside if obj is not None else None
