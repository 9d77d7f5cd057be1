"""bt_executor: intents -> reactive behaviour trees -> robot commands.

Each intent becomes a py_trees tree (see planner.py) ticked on every robot state, i.e. at the
driver's state rate, against the latest believed scene. A new intent supersedes the running one;
``stop`` halts at once; intent ids are remembered so a repeated intent is never executed twice.
A freshly started executor that finds the robot still running a command of an intent it never saw
(command ids are ``<intent id>/c<k>``: a previous executor process died mid-intent) aborts that
intent cleanly instead of guessing how far it got: Stop, and bt/status ``failed`` with the reason
"executor restarted during <intent>: aborted" (once per intent). What the previous lifetimes did is
read from the run's journal (``journal``; under the runner one file per run, see
runtime/run_state.py): every intent started and every intent ended, written before the outputs go
out. So a restarted executor aborts exactly the intents that were started and never ended, and
never reports (nor runs) an intent that had ended. Without a journal it falls back on the robot
state: its first one showing an ended command of an unknown intent is reported the same way.
``teleop`` hands the arm to the operator: palm motion (relative to where the hand was when
control was taken, clutched when the hand leaves) drives the end effector, hand yaw the 7th joint.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Optional

import msgspec
import numpy as np
import py_trees
from py_trees.common import Status

from runtime.geometry import in_world, quat_to_matrix, yaw_of
from runtime.node import Node, Output, on
from runtime.run_state import run_state_path
from runtime.service import data_dir
from schemas import INTENT_ENDED, BtNode, BtStatus, HandFrame, Intent, RobotCommand, RobotState, RobotTeleop, SceneObjects, Stop, StopRequest

from schemas.actions import load_actions

from .actions import BUILDERS, check_against
from .behaviours import Run, halt
from .motions import MotionConfig, Recipes
from .planner import Infeasible, Planner
from .world import World, WorldConfig


class TeleopConfig(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    scale: float = 1.5  # end-effector metres per metre of palm motion
    hand: str = "right"


class ExecutorConfig(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    world: WorldConfig = msgspec.field(default_factory=WorldConfig)
    motion: MotionConfig = msgspec.field(default_factory=MotionConfig)
    teleop: TeleopConfig = msgspec.field(default_factory=TeleopConfig)
    max_attempts: int = 3
    status_period_s: float = 0.2
    ambiguity_ratio: float = 0.8  # an alternative object this close in confidence: ask the user to take over
    journal: str = "auto"  # intents started / ended, kept across restarts: a path, "" (none), auto (the run's)
    grammar: str = ""  # the actions to carry out (path; empty = data/gestures/grammar.yaml), checked at start


CONTROL = ("stop", "teleop")  # actions the executor carries out itself, without a tree


class Journal:
    """Append-only ``start <intent>`` / ``end <intent> <state>`` lines, flushed as written (a
    SIGKILL loses nothing the OS has). Read back by the next lifetime of the executor."""

    def __init__(self, path: Optional[Path]) -> None:
        self.path = path
        self.started: dict[str, None] = {}   # insertion-ordered sets
        self.ended: dict[str, str] = {}
        self.file = None
        if path is None:
            return
        if path.exists():
            for line in path.read_text(errors="replace").splitlines():
                word, _, rest = line.partition(" ")
                iid, _, state = rest.partition(" ")
                if word == "start" and iid:
                    self.started[iid] = None
                elif word == "end" and iid:
                    self.ended[iid] = state
        self.file = open(path, "a", encoding="utf-8")

    @property
    def unfinished(self) -> list[str]:
        return [i for i in self.started if i not in self.ended]

    def _write(self, line: str) -> None:
        if self.file is not None:
            self.file.write(line + "\n")
            self.file.flush()

    def start(self, intent_id: str) -> None:
        self.started[intent_id] = None
        self._write(f"start {intent_id}")

    def end(self, intent_id: str, state: str) -> None:
        if intent_id not in self.ended:
            self.ended[intent_id] = state
            self._write(f"end {intent_id} {state}")

    def close(self) -> None:
        if self.file is not None:
            self.file.close()
            self.file = None


class Teleop:
    """Clutched relative mapping from the palm to the end effector."""

    def __init__(self, cfg: TeleopConfig) -> None:
        self.cfg = cfg
        self.seq = 0
        self.anchor: Optional[tuple[np.ndarray, np.ndarray, float, float]] = None  # palm0, ee0, yaw0, hand_yaw0

    def target(self, msg: HandFrame, robot: RobotState) -> Optional[RobotTeleop]:
        hand = next((h for h in msg.hands if h.side == self.cfg.hand), None)
        if hand is None:
            self.anchor = None  # clutch: the arm holds still until the hand is back
            return None
        palm = in_world(msg.sensor_pose, hand.palm_position)
        direction = quat_to_matrix(msg.sensor_pose.orientation) @ np.asarray(hand.direction)
        hand_yaw = math.atan2(direction[1], direction[0])
        if self.anchor is None:  # clutch in: from here on, motion is relative
            self.anchor = (palm, np.asarray(robot.ee_pose.position), yaw_of(robot.ee_pose.orientation), hand_yaw)
        palm0, ee0, yaw0, hand_yaw0 = self.anchor
        grip = hand.grab_strength
        self.seq += 1
        return RobotTeleop(stamp=msg.stamp, seq=self.seq, active=True,
                           ee_target=tuple(float(v) for v in ee0 + self.cfg.scale * (palm - palm0)),
                           yaw=float(yaw0 + math.remainder(hand_yaw - hand_yaw0, 2 * math.pi)),
                           gripper=None if grip is None else float(0.08 * (1.0 - grip)))


class BtExecutor(Node):
    name = "bt_executor"
    publishes = ("robot/cmd", "bt/status", "robot/teleop", "robot/stop")

    def __init__(self, config: ExecutorConfig) -> None:
        self.cfg = config
        self.world = World(config.world)
        grammar = config.grammar or str(data_dir() / "gestures" / "grammar.yaml")
        actions = load_actions(grammar)
        check_against(actions, CONTROL, grammar)
        self.planner = Planner(Recipes(config.motion), actions, BUILDERS)
        self.run: Optional[Run] = None
        self.root: Optional[py_trees.behaviour.Behaviour] = None
        self.journal = Journal(run_state_path("bt_executor.journal", config.journal))
        # a previous lifetime's intents are never run again; those it left unfinished are aborted
        self.seen_intents: set[str] = set(self.journal.started) | set(self.journal.ended)
        self.orphans: list[str] = self.journal.unfinished
        self.teleop: Optional[Teleop] = None
        self.last_status: Optional[bytes] = None
        self.last_status_stamp = -1e9
        self.last_said: Optional[tuple] = None  # what last_status says, cheap to compare (_tick)
        self.view: Optional[TreeView] = None

    def service_status(self) -> dict:
        stale = self.world.robot_order.stale
        return {"stale_robot_states": stale} if stale else {}

    # ---- inputs ---------------------------------------------------------------------------
    @on("scene/objects")
    def on_scene(self, msg: SceneObjects) -> list[Output]:
        self.world.update_scene(msg)
        return []

    @on("robot/state")
    def on_robot(self, msg: RobotState) -> list[Output]:
        fresh = self.world.robot is None
        if not self.world.update_robot(msg):
            return []  # overtaken on the bus by a newer state: the tree ticked on that one
        return self._journaled(self._abort_orphan(msg, fresh) + self._tick())

    def _journaled(self, out: list[Output]) -> list[Output]:
        """Every intent that ends is written to the journal before its status goes out."""
        for topic, msg in out:
            if topic == "bt/status" and msg.intent_id and msg.state in INTENT_ENDED:
                self.journal.end(msg.intent_id, msg.state)
        return out

    def _abort_orphan(self, msg: RobotState, fresh: bool) -> list[Output]:
        """Intents a previous executor process left unfinished: abort each (once) and say so.

        With a journal they are known exactly (started, never ended), reported on the first robot
        state, with a Stop when the robot still runs one of their commands; an intent that had
        ended is never reported again. Without one (or for a command the journal does not know),
        a command still accepted/running for an intent this process never saw is aborted the same
        way, and on the first robot state without a journal an ended one is reported too (the
        executor died between two commands of it, or it may have finished: it cannot know)."""
        cmd = msg.command
        live = cmd is not None and cmd.state in ("accepted", "running")
        intent_id, sep, k = cmd.id.rpartition("/c") if cmd is not None else ("", "", "")
        cmd_intent = intent_id if sep and intent_id and k.isdigit() else None
        orphans, self.orphans = (self.orphans if fresh else []), ([] if fresh else self.orphans)
        if cmd_intent and cmd_intent not in self.seen_intents and (
                live or (fresh and self.journal.file is None and cmd.state in ("succeeded", "failed", "preempted"))):
            orphans.append(cmd_intent)
        out: list[Output] = []
        for iid in orphans:
            self.seen_intents.add(iid)  # once; and a late copy of that intent is not run again
            if live and iid == cmd_intent and self.run is None:  # our own command would preempt it anyway
                out.append(("robot/cmd", RobotCommand(stamp=msg.stamp, id=f"{iid}/abort", op=Stop(), intent_id=iid)))
            out.append(("bt/status", BtStatus(stamp=msg.stamp, intent_id=iid, state="failed",
                                              reason=f"executor restarted during {iid}: aborted")))
        return out

    @on("hand/frame")
    def on_hand(self, msg: HandFrame) -> list[Output]:
        self.world.update_hand(msg)
        if self.teleop is None or self.world.robot is None:
            return []
        target = self.teleop.target(msg, self.world.robot)
        return [("robot/teleop", target)] if target is not None else []

    @on("intent")
    def on_intent(self, msg: Intent) -> list[Output]:
        if msg.id in self.seen_intents:
            return []  # idempotent: an intent id runs at most once (in any lifetime of this run)
        self.seen_intents.add(msg.id)
        self.journal.start(msg.id)
        return self._journaled(self._start(msg))

    def _start(self, msg: Intent) -> list[Output]:
        out = self._cancel(msg.stamp, f"superseded by {msg.id}") if self.run is not None else []
        if msg.action in CONTROL:
            return out + (self._stop(msg) if msg.action == "stop" else self._teleop(msg))
        if self.world.robot is None:
            return out + [("bt/status", self._status(msg.stamp, msg.id, "refused", reason="no robot state yet"))]
        if self.teleop is not None:
            out += self._end_teleop(msg.stamp)
        rival = self._rival(msg)
        if rival is not None:
            # cannot disambiguate: rather than guess, hand the arm to the user
            self.teleop = Teleop(self.cfg.teleop)
            return out + [("bt/status", self._status(
                msg.stamp, msg.id, "refused",
                reason=f"cannot tell the {msg.target_object} from the {rival}: please take over "
                       f"(teleoperation on; thumbs up hands control back)"))]
        run = Run(self.world, msg.id, self.cfg.max_attempts)
        try:
            root = self.planner.tree(msg, run)
        except Infeasible as exc:
            return out + [("bt/status", self._status(msg.stamp, msg.id, "refused", reason=str(exc)))]
        self.run, self.root, self.view = run, root, TreeView(root)
        return out + self._tick(force_status=True)

    def _rival(self, intent: Intent) -> Optional[str]:
        """An object the user may as well have meant, or None."""
        for alt in intent.alternatives:
            if (alt.action == intent.action and alt.target_object not in (None, intent.target_object)
                    and alt.confidence >= self.cfg.ambiguity_ratio * intent.confidence):
                return alt.target_object
        return None

    # ---- ticking --------------------------------------------------------------------------
    def _tick(self, force_status: bool = False) -> list[Output]:
        if self.root is None:
            return []
        self.root.tick_once()
        run = self.run
        out: list[Output] = [("robot/cmd", c) for c in run.outbox]
        run.outbox.clear()
        status = self.root.status
        if status == Status.RUNNING:
            # what a running status says, less its stamp: when it equals the last one published
            # and the period has not passed, the status is not due and need not be built (each tick)
            tip = self.root.tip()
            said = (self.view, run.intent_id, tip.name if tip is not None else "", tuple(run.history),
                    self.view.statuses())
            if (not force_status and said == self.last_said
                    and self.world.stamp - self.last_status_stamp < self.cfg.status_period_s):
                return out
            status_msg = self._status(self.world.stamp, run.intent_id, "running")
            if force_status:
                out.append(("bt/status", status_msg))
            elif self._status_due(status_msg):
                self.last_said = said  # _status_due keeps last_status only here
                out.append(("bt/status", status_msg))
            return out
        state = "succeeded" if status == Status.SUCCESS else "failed"
        reason = "" if state == "succeeded" else (run.reason or self._failure_reason())
        out.append(("bt/status", self._status(self.world.stamp, run.intent_id, state, reason=reason)))
        self.run, self.root = None, None
        return out

    def _status_due(self, msg: BtStatus) -> bool:
        wire = msgspec.msgpack.encode(msgspec.structs.replace(msg, stamp=0.0))
        if wire != self.last_status or msg.stamp - self.last_status_stamp >= self.cfg.status_period_s:
            self.last_status, self.last_status_stamp = wire, msg.stamp
            return True
        return False

    def _failure_reason(self) -> str:
        failed = [n for n in self.root.iterate() if n.status == Status.FAILURE and not n.children]
        return f"{failed[-1].name} is false" if failed else "failed"

    def _status(self, stamp: float, intent_id: Optional[str], state: str, reason: str = "") -> BtStatus:
        tree, active = [], ""
        if self.root is not None:
            tree = self.view.snapshot()
            tip = self.root.tip()
            active = tip.name if tip is not None else ""
        plan = list(self.run.history) if self.run else []
        return BtStatus(stamp=stamp, intent_id=intent_id, state=state, active_node=active,
                        plan=plan, plan_index=max(0, len(plan) - 1), tree=tree, reason=reason)

    # ---- cancelling, stopping, teleoperation ----------------------------------------------------
    def _cancel(self, stamp: float, reason: str) -> list[Output]:
        run = self.run
        self.root.stop(Status.INVALID)
        halt(run)
        out: list[Output] = [("robot/cmd", c) for c in run.outbox]
        out.append(("bt/status", self._status(stamp, run.intent_id, "cancelled", reason=reason)))
        self.run, self.root = None, None
        return out

    def _stop(self, intent: Intent) -> list[Output]:
        """The operator's stop sign: on robot/stop, the safety channel (the robot's stop guard
        acknowledges it within 10 ms whatever the command stream carries; docs/reliability.md)."""
        request = StopRequest(stamp=intent.stamp, station=self.name, reason=f"stop gesture ({intent.id})")
        return [("robot/stop", request), ("bt/status", self._status(intent.stamp, intent.id, "succeeded", reason="stopped"))]

    def _teleop(self, intent: Intent) -> list[Output]:
        if intent.active is False or self.teleop is not None:
            return self._end_teleop(intent.stamp) + [
                ("bt/status", self._status(intent.stamp, intent.id, "succeeded", reason="control back to the robot"))]
        self.teleop = Teleop(self.cfg.teleop)
        return [("bt/status", self._status(intent.stamp, intent.id, "running",
                                           reason="teleoperation: the hand drives the arm"))]

    def _end_teleop(self, stamp: float) -> list[Output]:
        if self.teleop is None:
            return []
        seq = self.teleop.seq + 1
        self.teleop = None
        return [("robot/teleop", RobotTeleop(stamp=stamp, seq=seq, active=False))]

    def close(self) -> None:
        self.journal.close()


_STATUS_NAMES = {status: status.name for status in Status}  # Enum.name is a slow descriptor


class TreeView:
    """A built tree in depth-first pre-order. Trees are never changed after they are built, so
    the walk is done once; what changes tick to tick is only the statuses."""

    def __init__(self, root: py_trees.behaviour.Behaviour) -> None:
        self.root = root
        self.nodes: list[tuple[py_trees.behaviour.Behaviour, str, str, int]] = []
        todo = [(root, 0)]
        while todo:
            node, depth = todo.pop()
            self.nodes.append((node, node.name, type(node).__name__, depth))
            todo.extend((child, depth + 1) for child in reversed(node.children))

    def statuses(self) -> tuple:
        return tuple(node.status for node, *_ in self.nodes)

    def snapshot(self) -> list[BtNode]:
        """The tree with each node's last status."""
        return [BtNode(name=name, kind=kind, status=_STATUS_NAMES[node.status], depth=depth)
                for node, name, kind, depth in self.nodes]


NODE = BtExecutor
CONFIG = ExecutorConfig
