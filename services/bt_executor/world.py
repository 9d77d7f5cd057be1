"""The executor's belief about the world: perceived objects filtered over time, and the robot.

Perception misses objects for a moment and sees ghosts for a moment; acting on either would be
wrong. An object is believed once seen for ``confirm_s`` and kept (at its last pose) until unseen
for ``forget_s``. Semantic relations (inside, on top of, open) are recomputed from the believed
poses so a single flickering detection does not flip a precondition.
"""
from __future__ import annotations

import math
from typing import Iterable, Literal, Optional

import msgspec
import numpy as np

from runtime.geometry import in_world
from runtime.ordering import InOrder
from schemas import CommandStatus, HandFrame, RobotState, SceneObject, SceneObjects
from schemas.domain import COMMAND_ENDED, domain


class Track(msgspec.Struct, kw_only=True):
    obj: SceneObject
    first_seen: float
    last_seen: float


class UserHand(msgspec.Struct, kw_only=True):
    """The user's hand as last seen: palm centre in the world (m), how closed it is (0 open .. 1
    fist), and when."""

    palm: tuple[float, float, float]
    grab: float
    stamp: float


class ObjectGone(LookupError):
    """An object a plan step aims at is no longer seen (it vanished or was taken away mid-plan)."""

    def __init__(self, oid: str) -> None:
        super().__init__(f"object {oid!r} is no longer seen")
        self.oid = oid


class WorldConfig(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    confirm_s: float = 0.15
    forget_s: float = 1.0
    place_tolerance: float = 0.05
    workspace_x: tuple[float, float] = (0.30, 0.80)
    workspace_y: tuple[float, float] = (-0.40, 0.40)
    free_spot_clearance: float = 0.04
    user_hand: Literal["right", "left"] = "right"  # the hand things are handed to
    hand_lost_s: float = 0.3  # unseen this long, the hand is gone (a tracker drops a frame or two)
    # robot time a sent command may go unmentioned in the robot's states (it reports one the next
    # cycle): longer, it was lost on the way (a link cut as it was sent) and the motion re-plans
    command_lost_s: float = 0.5


class World:
    def __init__(self, cfg: WorldConfig) -> None:
        self.cfg = cfg
        self.tracks: dict[str, Track] = {}
        self.last_scene: Optional[float] = None
        self.robot: Optional[RobotState] = None
        self.robot_order = InOrder()
        self.stamp = 0.0
        self.command_log: dict[str, CommandStatus] = {}
        self.last_hand: Optional[UserHand] = None

    # ---- updates -------------------------------------------------------------------------
    def update_scene(self, msg: SceneObjects) -> None:
        self.stamp = max(self.stamp, msg.stamp)
        gap = msg.stamp - self.last_scene if self.last_scene is not None else 0.0
        self.last_scene = max(self.last_scene or msg.stamp, msg.stamp)
        if gap > self.cfg.forget_s:
            # no scene at all for a while (perception or its link was down): nothing went unseen,
            # so nothing is forgotten nor has to be confirmed again for that gap
            for track in self.tracks.values():
                track.last_seen += gap
        for obj in msg.objects:
            track = self.tracks.get(obj.id)
            if track is None or msg.stamp - track.last_seen > self.cfg.forget_s:
                self.tracks[obj.id] = Track(obj=obj, first_seen=msg.stamp, last_seen=msg.stamp)
            else:
                track.obj, track.last_seen = obj, msg.stamp
        for oid in [o for o, t in self.tracks.items() if msg.stamp - t.last_seen > self.cfg.forget_s]:
            del self.tracks[oid]

    def update_robot(self, msg: RobotState) -> bool:
        """Take the robot's state; False (and counted in ``robot_order.stale``) for one older than
        the newest seen, which overtook it on the bus: it is not the arm now. Its command's end is
        still a fact (a refusal answered just before a stop), so an ended command it reports is
        logged unless the log has that command ended already."""
        if not self.robot_order.fresh(msg):
            cmd, known = msg.command, msg.command and self.command_log.get(msg.command.id)
            if cmd is not None and cmd.state in COMMAND_ENDED and (known is None or known.state not in COMMAND_ENDED):
                self.command_log[cmd.id] = cmd
            return False
        self.stamp = max(self.stamp, msg.stamp)
        self.robot = msg
        if msg.command is not None:
            self.command_log[msg.command.id] = msg.command
        return True

    def update_hand(self, msg: HandFrame) -> None:
        # (the world's time stays the robot's and the scene's: trees tick on robot states)
        hand = next((h for h in msg.hands if h.side == self.cfg.user_hand), None)
        if hand is not None:
            palm = in_world(msg.sensor_pose, hand.palm_position)
            self.last_hand = UserHand(palm=tuple(float(v) for v in palm), grab=float(hand.grab_strength or 0.0),
                                      stamp=msg.stamp)

    # ---- queries ---------------------------------------------------------------------------
    @property
    def user_hand(self) -> Optional[UserHand]:
        """The user's hand, while it is in view."""
        hand = self.last_hand
        return hand if hand is not None and self.stamp - hand.stamp <= self.cfg.hand_lost_s else None

    def believed(self, track: Track) -> bool:
        """Seen continuously for confirm_s (a one-frame ghost never is)."""
        return track.last_seen - track.first_seen >= self.cfg.confirm_s

    def objects(self) -> list[SceneObject]:
        return [t.obj for t in self.tracks.values() if self.believed(t)]

    def get(self, oid: str) -> Optional[SceneObject]:
        track = self.tracks.get(oid)
        return track.obj if track is not None and self.believed(track) else None

    def require(self, oid: str) -> SceneObject:
        """The believed object ``oid``, or ObjectGone: a plan step needs it to aim."""
        obj = self.get(oid)
        if obj is None:
            raise ObjectGone(oid)
        return obj

    def position(self, oid: str) -> np.ndarray:
        return np.asarray(self.require(oid).pose.position)

    def held(self) -> Optional[str]:
        """What the gripper carries; a drawer handle in the hand is not a load."""
        held = self.robot.holding if self.robot is not None and self.robot.holding else \
            next((o.id for o in self.objects() if o.state.held), None)
        obj = self.get(held) if held else None
        return None if obj is not None and domain().kind(obj.kind).fixed else held

    def is_open(self, oid: str, fraction: float = 0.8) -> bool:
        obj = self.get(oid)
        return bool(obj and (obj.state.open_fraction or 0.0) >= fraction)

    def is_closed(self, oid: str, fraction: float = 0.02) -> bool:
        obj = self.get(oid)
        return bool(obj and (obj.state.open_fraction or 0.0) <= fraction)

    def inside(self, oid: str, container: str) -> bool:
        obj = self.get(oid)
        return bool(obj and obj.state.inside == container and self.held() != oid)

    def contents(self, container: str) -> list[str]:
        return [o.id for o in self.objects() if o.state.inside == container and o.id != self.held()]

    def above(self, oid: str) -> list[str]:
        """Objects resting on ``oid``."""
        return [o.id for o in self.objects() if o.state.on_top_of == oid and o.id != self.held()]

    def on_top_of(self, oid: str, base: str) -> bool:
        obj = self.get(oid)
        return bool(obj and obj.state.on_top_of == base and self.held() != oid)

    def at(self, oid: str, xy, tolerance: Optional[float] = None) -> bool:
        obj = self.get(oid)
        tol = self.cfg.place_tolerance if tolerance is None else tolerance
        return bool(obj and self.held() != oid and math.dist(obj.pose.position[:2], xy[:2]) <= tol)

    def lifted(self, oid: str, clearance: float = 0.05) -> bool:
        obj = self.get(oid)
        return bool(obj and obj.pose.position[2] - obj.size[2] / 2 >= clearance)

    def reachable(self, xy) -> bool:
        (x0, x1), (y0, y1) = self.cfg.workspace_x, self.cfg.workspace_y
        return x0 - 0.05 <= xy[0] <= x1 + 0.05 and y0 - 0.05 <= xy[1] <= y1 + 0.05

    def free_spot(self, footprint: float, near=(0.5, 0.0), exclude: Iterable[str] = (),
                  avoid: Iterable[tuple[tuple[float, float], float]] = ()) -> Optional[tuple]:
        """A table point (x, y) inside the workspace where a footprint of radius ``footprint`` touches
        nothing (and no ``avoid`` disc: (centre, radius), e.g. where the hand must pass later),
        nearest to ``near``; deterministic."""
        (x0, x1), (y0, y1) = self.cfg.workspace_x, self.cfg.workspace_y
        others = [o for o in self.objects() if o.id not in exclude and o.id != self.held()]
        discs = [(o.pose.position[:2], 0.5 * max(o.size[:2])) for o in others] + list(avoid)
        best = None
        for x in np.arange(x0 + 0.05, x1 - 0.02, 0.025):
            for y in np.arange(y0 + 0.03, y1 - 0.03 + 1e-9, 0.025):
                ok = all(math.dist((x, y), c) >= footprint + r + self.cfg.free_spot_clearance for c, r in discs)
                if ok:
                    d = math.dist((x, y), near)
                    if best is None or d < best[0]:
                        best = (d, (float(x), float(y)))
        return best[1] if best else None

    def spot_in(self, container: str, footprint: float, margin: float = 0.012) -> tuple[float, float]:
        """Where in a container an object of radius ``footprint`` goes, as far as possible from
        what is already inside: a bowl's centre; in a drawer, its open part (the front travel x
        open fraction of the tray)."""
        c = self.get(container)
        (cx, cy, _), (sx, sy, _) = c.pose.position, c.size
        drawer = domain().kind(c.kind).drawer
        if drawer is None:
            return (cx, cy)
        front = cx - sx / 2
        exposed = min(sx, drawer.travel * (c.state.open_fraction or 0.0))
        back = 0.04  # the hand must stay clear of the housing behind the open part
        xs = np.linspace(front + margin + footprint, front + max(exposed - back - footprint, margin + footprint), 4)
        fingers = 0.06  # the open fingers reach this far either side of the object's centre
        ys = np.linspace(cy - sy / 2 + fingers, cy + sy / 2 - fingers, 9)
        others = [self.get(o) for o in self.contents(container)]
        centre = ((xs[0] + xs[-1]) / 2, cy)
        best, best_score = centre, -1e9
        for x in xs:
            for y in ys:
                # room around it first (enough room is enough), then near the middle, away from walls
                gap = min((math.dist((x, y), o.pose.position[:2]) - 0.5 * max(o.size[:2]) - footprint
                           for o in others if o), default=1.0)
                score = min(gap, 0.03) - 0.2 * math.dist((x, y), centre)
                if score > best_score + 1e-9:
                    best, best_score = (float(x), float(y)), score
        return best

    def command(self, cid: str) -> Optional[CommandStatus]:
        return self.command_log.get(cid)

    def robot_time(self) -> float:
        """The robot's clock as its newest state tells it (0 before any)."""
        return self.robot.stamp if self.robot is not None else 0.0

    def command_lost(self, cid: str, sent_at: float) -> bool:
        """The robot, heard from since, has gone ``command_lost_s`` of its time since ``sent_at``
        (robot_time when sent) without ever mentioning command ``cid``."""
        return cid not in self.command_log and self.robot_time() - sent_at > self.cfg.command_lost_s
