"""Behaviours of the executor's trees: conditions that read the world, and motions that drive the
robot through the command protocol. Every behaviour gets the shared ``Run`` explicitly (no global
blackboard), so one executor process can hold several trees and tests stay independent."""
from __future__ import annotations

from typing import Callable, Optional

import numpy as np
import py_trees
from py_trees.common import Status

from schemas import Grasp, Operation, Release, RobotCommand, Stop

from .motions import Step, Wait
from .world import ObjectGone, World


class Run:
    """One intent's execution context: the world, the outbox, what happened so far."""

    def __init__(self, world: World, intent_id: str, max_attempts: int = 3) -> None:
        self.world = world
        self.intent_id = intent_id
        self.max_attempts = max_attempts
        self.outbox: list[RobotCommand] = []
        self.commands = 0
        self.reason = ""
        self.latched: set[str] = set()
        self.history: list[str] = []
        self.attempts: dict[str, int] = {}
        self.homes: dict[str, tuple[float, float]] = {}  # where objects were when the intent came

    def send(self, op: Operation) -> str:
        self.commands += 1
        cid = f"{self.intent_id}/c{self.commands}"
        self.outbox.append(RobotCommand(stamp=self.world.stamp, id=cid, op=op, intent_id=self.intent_id))
        return cid


class Condition(py_trees.behaviour.Behaviour):
    """SUCCESS while ``predicate(world)`` holds, FAILURE otherwise; re-checked every tick."""

    def __init__(self, name: str, run: Run, predicate: Callable[[World], bool]) -> None:
        super().__init__(name)
        self.run = run
        self.predicate = predicate

    def update(self) -> Status:
        return Status.SUCCESS if self.predicate(self.run.world) else Status.FAILURE


class Latched(Condition):
    """SUCCESS once the motion of the same key has succeeded in this run (for goals that leave no
    lasting trace in the scene, such as a pour or a relative move)."""

    def __init__(self, name: str, run: Run, key: str) -> None:
        super().__init__(name, run, lambda _w: key in run.latched)


class Motion(py_trees.behaviour.Behaviour):
    """Runs a recipe of command steps: each step is sent when the previous succeeded; RUNNING
    meanwhile. A failed command restarts the recipe from the current world, up to ``max_attempts``;
    then FAILURE with the driver's reason. If an object it watches moves before being grasped, the
    recipe restarts (re-plans) from the new pose."""

    def __init__(self, name: str, run: Run, recipe: Callable[[], list[Step]], latch: Optional[str] = None,
                 watch: tuple[str, ...] = (), moved_tolerance: float = 0.03, let_go_first: bool = False) -> None:
        super().__init__(name)
        self.run = run
        self.recipe = recipe
        self.latch = latch
        self.watch = watch
        self.moved_tolerance = moved_tolerance
        self.steps: list[Step] = []
        self.index = 0
        self.pending: Optional[str] = None
        self.sent_at = 0.0              # the robot's time when the pending command was sent
        self.watched: dict[str, np.ndarray] = {}
        self.released = False  # it let go of what it carried: the carry precondition is spent
        # With let_go_first, between a Grasp and the Release after it the motion must not be cut
        # short by its goal coming true (a drawer reaches "open" while the hand still holds it).
        self.let_go_first = let_go_first
        self.gripping = False

    def initialise(self) -> None:
        self.steps = self.recipe()
        self.index = 0
        self.pending = None
        self.waiting_until: Optional[float] = None
        self.released = False
        self.gripping = False
        world = self.run.world
        self.watched = {o: world.position(o) for o in self.watch if world.get(o) is not None}
        if not self.run.history or self.run.history[-1] != self.name:
            self.run.history.append(self.name)

    def update(self) -> Status:
        world = self.run.world
        if self._watched_moved():
            self.feedback_message = "scene changed: re-planning"
            self.initialise()
        if self.waiting_until is not None:
            if world.stamp < self.waiting_until:
                return Status.RUNNING
            self.waiting_until = None
            self.index += 1
        if self.pending is not None:
            status = world.command(self.pending)
            if status is None and world.command_lost(self.pending, self.sent_at):
                return self._failed(f"command {self.pending} never reached the robot")
            if status is None or status.state in ("accepted", "running"):
                return Status.RUNNING
            if status.state != "succeeded":
                return self._failed(status.reason or status.state)
            self.pending = None
            self.index += 1
        while self.index < len(self.steps):
            try:
                op = self.steps[self.index](world)
            except ObjectGone as exc:
                return self._failed(f"cannot plan step {self.index + 1}: {exc}")
            if isinstance(op, Wait):
                self.waiting_until = world.stamp + op.seconds
                return Status.RUNNING
            if op is not None:
                self.pending, self.sent_at = self.run.send(op), world.robot_time()
                self.released = self.released or isinstance(op, Release)
                self.gripping = self.let_go_first and (isinstance(op, Grasp) or (self.gripping and not self.released))
                return Status.RUNNING
            self.index += 1
        if self.latch:
            self.run.latched.add(self.latch)
        return Status.SUCCESS

    @property
    def holding_on(self) -> bool:
        """Its hand is on a fixture it must let go of before anything else happens."""
        return self.gripping and self.status == Status.RUNNING

    def _watched_moved(self) -> bool:
        world = self.run.world
        if self.index > 0 and world.held() in self.watch:
            return False
        for oid, p0 in self.watched.items():
            if world.get(oid) is not None and np.linalg.norm(world.position(oid)[:2] - p0[:2]) > self.moved_tolerance:
                return True
        return False

    def _failed(self, reason: str) -> Status:
        n = self.run.attempts[self.name] = self.run.attempts.get(self.name, 0) + 1
        self.feedback_message = reason
        if n >= self.run.max_attempts:
            self.run.reason = f"{self.name}: {reason} (after {n} attempts)"
            return Status.FAILURE
        self.initialise()
        return Status.RUNNING

    def terminate(self, new_status: Status) -> None:
        # Preempted by a higher-priority branch: the next command preempts in the driver; if the
        # whole run is cancelled the executor sends Stop itself.
        self.pending = None


def halt(run: Run) -> None:
    run.send(Stop())
