"""Motion recipes: how each manipulation unfolds as robot-command primitives.

A recipe is a list of steps; each step is a function of the current world returning one operation
(or None to skip), evaluated only when the step starts, so every approach uses the latest pose.
Grasp geometry per object kind, from the hints of the domain catalogue (schemas/domain.py): top-down
grasps across the narrow side, at any yaw for round things or at a kind's fixed yaw; by the rim for
vessels wider than the gripper; a side grasp for pouring (the opening must stay free). A drawer's
travel and handle come from its kind too.
"""
from __future__ import annotations

import math
from typing import Callable, Optional

import msgspec
import numpy as np

from runtime.geometry import matrix_to_quat, quat_about_z, yaw_of
from schemas import Grasp, MoveTo, Operation, Push, Release, RotateWrist, SceneObject, SetGripper, Tilt
from schemas.domain import domain

from .world import World

Step = Callable[[World], Optional[Operation]]

# Gripper pointing horizontally along +y (approaching from -y), fingers closing along world x: the
# pouring grasp, which leaves the opening free.
SIDE_GRASP = matrix_to_quat([[0.0, 1.0, 0.0], [0.0, 0.0, -1.0], [-1.0, 0.0, 0.0]])


class Wait(msgspec.Struct, kw_only=True):
    """Not a robot command: the recipe holds still for ``seconds`` (e.g. while contents pour)."""

    seconds: float


class MotionConfig(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    approach: float = 0.10  # clearance above the tallest thing on the way (m)
    speed: float = 0.5  # m/s for free moves (the teleoperation limit too)
    slow: float = 0.12  # m/s near objects
    near: float = 0.04  # the slow part of an approach to or retreat from contact (m)
    grasp_depth: float = 0.025  # how far below an object's top the pads close (m)
    min_grasp_z: float = 0.022  # the pads never go lower (m above the table)
    open_width: float = 0.08
    drop_clearance: float = 0.012  # release this high above the support surface (m)
    rim_inset: float = 0.003  # rim grasps: pads this far inside a vessel's outer radius (m)
    rim_depth: float = 0.012
    side_grasp_lift: float = 0.0125  # side grasps close this far above the object's centre (m)
    pour_offset: float = 0.06  # the pouring object's centre beside the container's axis (+x, m)
    pour_height: float = 0.17  # height of the pouring object's centre (m)
    pour_wait_s: float = 1.0
    push_gap: float = 0.03  # start this far behind an object's face (m)
    handle_width: float = 0.04  # gripper opening around the handle bar (m)


def top(obj: SceneObject) -> float:
    return obj.pose.position[2] + obj.size[2] / 2


def bottom(obj: SceneObject) -> float:
    return obj.pose.position[2] - obj.size[2] / 2


def grasp_yaw(obj: SceneObject) -> float:
    """The kind's grasp yaw: any (round things: 0), a fixed one (a mug's fingers clear of its
    handle), or across the object's narrower horizontal side."""
    hint = domain().kind(obj.kind).grasp.yaw
    if hint == "any":
        return 0.0
    if hint != "narrow_side":
        return float(hint)
    yaw = yaw_of(obj.pose.orientation)
    if obj.size[1] > obj.size[0]:
        yaw += math.pi / 2
    return (yaw + math.pi / 2) % math.pi - math.pi / 2  # the gripper is symmetric


def grasp_point(obj: SceneObject, cfg: MotionConfig) -> tuple[np.ndarray, float, float]:
    """(pad-centre point, gripper yaw, opening) of a top-down grasp: a rim grasp by the +x wall, the
    rest over the centre, gripping the upper part."""
    p = np.asarray(obj.pose.position, dtype=float)
    hint = domain().kind(obj.kind).grasp
    opening = hint.opening or cfg.open_width
    if hint.at == "rim":
        radius = obj.size[0] / 2 - cfg.rim_inset
        return np.array([p[0] + radius, p[1], top(obj) - cfg.rim_depth]), grasp_yaw(obj), opening
    z = max(top(obj) - min(cfg.grasp_depth, obj.size[2] / 2), cfg.min_grasp_z)
    return np.array([p[0], p[1], z]), grasp_yaw(obj), opening


def cruise_height(world: World, cfg: MotionConfig, held: Optional[SceneObject] = None) -> float:
    tallest = max([top(o) for o in world.objects() if not domain().kind(o.kind).fixed and (held is None or o.id != held.id)]
                  + [0.1])
    return tallest + (held.size[2] if held is not None else 0.0) + cfg.approach


def move(p, yaw: Optional[float] = None, speed: float = 0.35, orientation=None) -> MoveTo:
    quat = orientation if orientation is not None else (quat_about_z(yaw) if yaw is not None else None)
    return MoveTo(position=tuple(float(v) for v in p), orientation=quat, speed=speed)


class Recipes:
    """Step lists for every manipulation; each reads the world when its step starts."""

    def __init__(self, cfg: MotionConfig) -> None:
        self.cfg = cfg
        self.side_held: dict[str, bool] = {}  # how each object was last grasped (side or top)

    # ---- picking and placing -------------------------------------------------------------
    def pick(self, oid: str, side: bool = False) -> list[Step]:
        """Open, go above (or beside, for a side grasp), close in, grasp, lift."""
        cfg = self.cfg
        plan: dict = {}

        def aim(world: World):
            obj = world.require(oid)
            if side:
                p = np.asarray(obj.pose.position, dtype=float)
                plan["grasp"] = np.array([p[0], p[1], p[2] + cfg.side_grasp_lift])
                plan["orient"], plan["width"] = SIDE_GRASP, cfg.open_width
                plan["entry"] = plan["grasp"] - np.array([0.0, 0.12, 0.0])
            else:
                point, yaw, width = grasp_point(obj, cfg)
                plan["grasp"], plan["orient"], plan["width"] = point, quat_about_z(yaw), width
                plan["entry"] = point + np.array([0.0, 0.0, 0.08])
            plan["cruise"] = cruise_height(world, cfg)
            self.side_held[oid] = side
            return SetGripper(width=plan["width"])

        def over(world: World):
            e = plan["entry"]
            if side:  # straight to the side of the object: a horizontal hand can't descend past the table
                return None
            return move((e[0], e[1], max(e[2], plan["cruise"])), orientation=plan["orient"], speed=cfg.speed)

        return [
            self.clear_up(),
            aim,
            over,
            # down to just above it in free space (a side grasp comes in low, beside others: slowly)
            lambda w: move(plan["entry"], orientation=plan["orient"], speed=cfg.slow if side else cfg.speed),
            lambda w: move(plan["grasp"], orientation=plan["orient"], speed=cfg.slow),
            lambda w: Grasp(object_id=oid),
            *self.rise(lambda w: plan["cruise"]),
        ]

    def clear_up(self) -> Step:
        """Rise straight up to cruise height if the hand is low (a previous motion may have ended
        early, its goal reached, with the fingers still around what it put down)."""
        def up(world: World):
            ee = world.robot.ee_pose.position
            cruise = cruise_height(world, self.cfg)
            return None if ee[2] >= cruise - 0.02 else move((ee[0], ee[1], cruise), speed=self.cfg.slow)
        return up

    def rise(self, cruise: Callable[[World], float]) -> list[Step]:
        """Straight up to ``cruise(world)``: slowly for the first ``near`` (off the support, out
        of the grasp), then at free speed; nothing if the hand is that high already."""
        cfg = self.cfg
        plan: dict = {}

        def off(world: World):
            ee = world.robot.ee_pose.position
            plan["xy"], plan["z"] = (ee[0], ee[1]), cruise(world)
            if ee[2] >= plan["z"] - 0.02:
                return None
            return move((ee[0], ee[1], min(ee[2] + cfg.near, plan["z"])), speed=cfg.slow)

        def up(world: World):
            ee = world.robot.ee_pose.position
            return None if ee[2] >= plan["z"] - 0.02 else move((*plan["xy"], plan["z"]), speed=cfg.speed)

        return [off, up]

    def lift(self, oid: str) -> list[Step]:
        return self.rise(lambda w: cruise_height(w, self.cfg, w.get(oid)))

    def lower_onto(self, oid: str, target: Callable[[World], tuple[float, float, float]]) -> list[Step]:
        """Carry the held ``oid`` so its centre is over ``target(world)`` = (x, y, support height),
        lower it onto the support and release."""
        plan: dict = {}
        return self.carry_to(oid, target, plan) + self.let_go(plan)

    def carry_to(self, oid: str, target: Callable[[World], tuple[float, float, float]], plan: dict) -> list[Step]:
        """Carry the held ``oid`` so its centre is over ``target(world)`` = (x, y, support height)
        and lower it to just above the support, still held; ``plan`` keeps where it went, for
        ``let_go``. The hand-to-object offset is measured, not assumed, so a bowl carried by its rim
        or an object that shifted in the grasp still lands on target."""
        cfg = self.cfg

        def aim(world: World):
            held = world.get(oid)
            ee = np.asarray(world.robot.ee_pose.position, dtype=float)
            offset = ee - np.asarray(held.pose.position) if held is not None else np.array([0.0, 0.0, 0.05])
            offset[2] = ee[2] - bottom(held) if held is not None else 0.05
            x, y, z = target(world)
            plan["down"] = (x + offset[0], y + offset[1], z + offset[2] + cfg.drop_clearance)
            plan["cruise"] = max(cruise_height(world, cfg, held), z + offset[2] + cfg.approach)
            return None

        return [
            aim,
            *self.rise(lambda w: plan["cruise"]),  # lift clear before travelling
            lambda w: move((plan["down"][0], plan["down"][1], plan["cruise"]), speed=cfg.speed),
            lambda w: move((plan["down"][0], plan["down"][1], plan["down"][2] + cfg.near), speed=cfg.speed),
            lambda w: move(plan["down"], speed=cfg.slow),
        ]

    def let_go(self, plan: dict) -> list[Step]:
        """Open the gripper where ``carry_to`` brought the object, and rise back to cruise height."""
        cfg = self.cfg
        return [
            lambda w: Release(width=cfg.open_width),
            lambda w: move((plan["down"][0], plan["down"][1], plan["cruise"]), speed=cfg.speed),
        ]

    def place_at(self, oid: str, xy) -> list[Step]:
        return self.lower_onto(oid, lambda w: (xy[0], xy[1], 0.0))

    def place_on(self, oid: str, base: str) -> list[Step]:
        def target(world: World):
            b = world.require(base)
            return (b.pose.position[0], b.pose.position[1], top(b))
        return self.lower_onto(oid, target)

    def put_into(self, oid: str, container: str) -> list[Step]:
        """Lower ``oid`` into the container, at the free spot farthest from what is inside."""
        plan: dict = {}

        def target(world: World):
            c, obj = world.require(container), world.require(oid)
            if "xy" not in plan:
                plan["xy"] = world.spot_in(container, 0.5 * max(obj.size[:2]))
            return (plan["xy"][0], plan["xy"][1], bottom(c) + 0.008)
        return self.lower_onto(oid, target)

    # ---- drawer -----------------------------------------------------------------------------
    def slide_drawer(self, did: str, fraction: float) -> list[Step]:
        """Take the handle bar (fingers along x) and slide the tray to ``fraction`` open: it opens
        toward the robot (-x); the handle sits in front of the tray's front face at its rim."""
        cfg = self.cfg
        plan: dict = {}
        yaw = math.pi / 2

        def aim(world: World):
            d = world.require(did)
            tray = domain().kind(d.kind).drawer
            p = np.asarray(d.pose.position, dtype=float)
            plan["handle"] = p + np.array([-d.size[0] / 2 - tray.handle_standoff, 0.0, d.size[2] / 2 + tray.handle_drop])
            plan["shift"] = -tray.travel * (fraction - (d.state.open_fraction or 0.0))
            plan["cruise"] = cruise_height(world, cfg)
            return SetGripper(width=cfg.handle_width)

        def slid():
            return plan["handle"] + np.array([plan["shift"], 0.0, 0.0])

        return [
            self.clear_up(),
            aim,
            lambda w: move(plan["handle"] + np.array([0.0, 0.0, 0.08]), yaw=yaw, speed=cfg.speed),
            lambda w: move(plan["handle"], yaw=yaw, speed=cfg.slow),
            lambda w: Grasp(object_id=did),
            lambda w: move(slid(), yaw=yaw, speed=0.1),
            lambda w: Release(width=cfg.handle_width),
            lambda w: move(slid() + np.array([0.0, 0.0, 0.10]), yaw=yaw, speed=cfg.speed),
        ]

    # ---- pouring, rotating, pushing ---------------------------------------------------------
    def pour(self, oid: str, container: str, angle: float) -> list[Step]:
        """Hold the (side-grasped) object beside the container (+x of it) and tilt it about world y
        so its opening turns toward the container; hold while the contents fall; tilt back."""
        cfg = self.cfg

        def over(world: World):
            c = world.require(container)
            return move((c.pose.position[0] + cfg.pour_offset, c.pose.position[1], cfg.pour_height), speed=cfg.slow)

        return [
            over,
            lambda w: Tilt(angle=-angle, axis=(0.0, 1.0, 0.0), speed=1.0),
            lambda w: Wait(seconds=cfg.pour_wait_s),
            lambda w: Tilt(angle=angle, axis=(0.0, 1.0, 0.0), speed=1.0),
        ]

    def rotate_held(self, angle: float) -> list[Step]:
        return [lambda w: RotateWrist(angle=angle, relative=True)]

    def push(self, oid: str, direction, distance: float) -> list[Step]:
        cfg = self.cfg
        d = np.asarray(direction, dtype=float)
        d = d / (np.linalg.norm(d) or 1.0)
        plan: dict = {}

        def behind(world: World):
            obj = world.require(oid)
            p = np.asarray(obj.pose.position, dtype=float)
            reach = 0.5 * max(obj.size[:2]) + cfg.push_gap + 0.01
            start = p - d * reach
            start[2] = bottom(obj) + min(0.03, obj.size[2] / 2)
            plan["start"] = start
            plan["cruise"] = cruise_height(world, cfg)
            return move((start[0], start[1], plan["cruise"]), yaw=math.atan2(d[1], d[0]), speed=cfg.speed)

        return [
            self.clear_up(),
            lambda w: SetGripper(width=0.0),
            behind,
            lambda w: move(plan["start"], speed=cfg.slow),
            lambda w: Push(direction=tuple(float(v) for v in d), distance=distance + cfg.push_gap, speed=0.1),
            lambda w: move(np.asarray(w.robot.ee_pose.position) + np.array([0.0, 0.0, cfg.approach]), speed=cfg.speed),
        ]

    def move_by(self, delta) -> list[Step]:
        plan: dict = {}

        def go(world: World):
            plan.setdefault("target", np.asarray(world.robot.ee_pose.position) + np.asarray(delta))
            return move(plan["target"], speed=self.cfg.speed)

        return [go]
