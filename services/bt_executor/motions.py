"""Motion recipes: how each manipulation unfolds as robot-command primitives.

A recipe is a list of steps; each step is a function of the current world returning one operation
(or None to skip), evaluated only when the step starts, so every approach uses the latest pose.
Grasp geometry per object kind: top-down grasps across the narrow side for boxes and cans, the rim
for bowls, a side grasp for pouring (the opening must stay free).
"""
from __future__ import annotations

import math
from typing import Callable, Optional

import msgspec
import numpy as np

from runtime.geometry import quat_about_z, yaw_of
from schemas import Grasp, MoveTo, Operation, Push, Release, RotateWrist, SceneObject, SetGripper, Tilt

from .world import World

Step = Callable[[World], Optional[Operation]]

# Gripper pointing horizontally along +x (away from the robot), fingers closing along world y.
SIDE_GRASP = (0.0, math.sin(math.pi / 4), 0.0, math.cos(math.pi / 4))


class MotionConfig(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    approach: float = 0.12  # clearance above the tallest thing on the way (m)
    speed: float = 0.35  # m/s for free moves
    slow: float = 0.12  # m/s near objects
    grasp_depth: float = 0.025  # how far below an object's top the pads close (m)
    open_width: float = 0.08
    drop_clearance: float = 0.01  # release this high above the support surface (m)
    pour_offset: float = 0.07  # lateral distance of the pouring object from the container's axis (m)
    push_gap: float = 0.03  # start this far behind an object's face (m)
    rim_wall: float = 0.012  # bowl wall thickness assumed for rim grasps (m)


def top(obj: SceneObject) -> float:
    return obj.pose.position[2] + obj.size[2] / 2


def bottom(obj: SceneObject) -> float:
    return obj.pose.position[2] - obj.size[2] / 2


def grasp_yaw(obj: SceneObject) -> float:
    """Close the fingers across the object's narrower horizontal side."""
    yaw = yaw_of(obj.pose.orientation)
    if obj.size[1] > obj.size[0]:
        yaw += math.pi / 2  # fingers close along the body's x side
    # fingers are symmetric: keep the wrist near its neutral turn
    return (yaw + math.pi / 2) % math.pi - math.pi / 2


def grasp_point(obj: SceneObject, cfg: MotionConfig) -> tuple[np.ndarray, float]:
    """Where the point between the pads goes, and the gripper yaw, for a top-down grasp."""
    p = np.asarray(obj.pose.position, dtype=float)
    if obj.kind == "bowl":
        radius = obj.size[0] / 2 - cfg.rim_wall / 2
        return np.array([p[0] - radius, p[1], top(obj) - cfg.grasp_depth * 0.8]), math.pi / 2
    depth = min(cfg.grasp_depth, obj.size[2] / 2)
    return np.array([p[0], p[1], top(obj) - depth]), grasp_yaw(obj)


def cruise_height(world: World, cfg: MotionConfig, held: Optional[SceneObject] = None) -> float:
    tallest = max([top(o) for o in world.objects() if o.kind != "drawer"] + [0.0])
    hang = (held.size[2] if held is not None else 0.0)
    return tallest + hang + cfg.approach


def move(p, yaw: Optional[float] = None, speed: float = 0.35, orientation=None) -> MoveTo:
    quat = orientation if orientation is not None else (quat_about_z(yaw) if yaw is not None else None)
    return MoveTo(position=tuple(float(v) for v in p), orientation=quat, speed=speed)


class Recipes:
    """Step lists for every manipulation; each reads the world when its step starts."""

    def __init__(self, cfg: MotionConfig) -> None:
        self.cfg = cfg
        self.grasp_offset: dict[str, float] = {}  # EE height above the held object's bottom

    # ---- picking and placing -------------------------------------------------------------
    def pick(self, oid: str, side: bool = False) -> list[Step]:
        cfg = self.cfg
        plan: dict = {}

        def aim(world: World):
            obj = world.get(oid)
            if side:
                p = np.asarray(obj.pose.position, dtype=float)
                plan["grasp"], plan["orient"] = np.array([p[0] - 0.01, p[1], p[2]]), SIDE_GRASP
            else:
                point, yaw = grasp_point(obj, cfg)
                plan["grasp"], plan["orient"] = point, quat_about_z(yaw)
            plan["cruise"] = cruise_height(world, cfg)
            self.grasp_offset[oid] = float(plan["grasp"][2] - bottom(obj))
            g = plan["grasp"]
            behind = g - np.array([0.12, 0.0, 0.0]) if side else g
            return move((behind[0], behind[1], plan["cruise"]), orientation=plan["orient"], speed=cfg.speed)

        def pre_grasp(world: World):
            g = plan["grasp"]
            if side:
                return move(g - np.array([0.12, 0.0, 0.0]), orientation=plan["orient"], speed=cfg.slow)
            return None

        return [
            lambda w: SetGripper(width=cfg.open_width),
            aim,
            pre_grasp,
            lambda w: move(plan["grasp"], orientation=plan["orient"], speed=cfg.slow),
            lambda w: Grasp(object_id=oid),
            lambda w: move((plan["grasp"][0], plan["grasp"][1], plan["cruise"]), speed=cfg.slow),
        ]

    def lift(self, oid: str) -> list[Step]:
        def up(world: World):
            ee = world.robot.ee_pose.position
            return move((ee[0], ee[1], cruise_height(world, self.cfg, world.get(oid))), speed=self.cfg.slow)
        return [up]

    def lower_onto(self, oid: str, target: Callable[[World], tuple[float, float, float]]) -> list[Step]:
        """Carry the held ``oid`` over ``target(world)`` = (x, y, support height) and release it."""
        cfg = self.cfg
        plan: dict = {}

        def up(world: World):
            x, y, z = target(world)
            held = world.get(oid)
            offset = self.grasp_offset.get(oid, (held.size[2] / 2) if held else 0.05)
            plan["down"] = (x, y, z + offset + cfg.drop_clearance)
            plan["cruise"] = max(cruise_height(world, cfg, held), z + offset + cfg.approach)
            ee = world.robot.ee_pose.position
            if ee[2] >= plan["cruise"] - 0.02:
                return None
            return move((ee[0], ee[1], plan["cruise"]), speed=cfg.slow)  # lift clear before travelling

        return [
            up,
            lambda w: move((plan["down"][0], plan["down"][1], plan["cruise"]), speed=cfg.speed),
            lambda w: move(plan["down"], speed=cfg.slow),
            lambda w: Release(width=cfg.open_width),
            lambda w: move((plan["down"][0], plan["down"][1], plan["cruise"]), speed=cfg.speed),
        ]

    def place_at(self, oid: str, xy) -> list[Step]:
        return self.lower_onto(oid, lambda w: (xy[0], xy[1], 0.0))

    def place_on(self, oid: str, base: str) -> list[Step]:
        def target(world: World):
            b = world.get(base)
            return (b.pose.position[0], b.pose.position[1], top(b))
        return self.lower_onto(oid, target)

    def put_into(self, oid: str, container: str) -> list[Step]:
        def target(world: World):
            c = world.get(container)
            floor = bottom(c) + 0.01
            return (c.pose.position[0], c.pose.position[1], floor)
        return self.lower_onto(oid, target)

    # ---- drawer -----------------------------------------------------------------------------
    def slide_drawer(self, did: str, opening: bool, travel: float) -> list[Step]:
        """Hook the handle from above and pull it toward the robot (open) or push it back (close).
        The drawer opens along -x; its handle is on the face toward the robot."""
        cfg = self.cfg
        plan: dict = {}

        def over_handle(world: World):
            d = world.get(did)
            p = np.asarray(d.pose.position, dtype=float)
            handle = np.array([p[0] - d.size[0] / 2 - 0.025, p[1], top(d) - 0.03])
            plan["handle"] = handle
            plan["cruise"] = cruise_height(world, cfg)
            return move((handle[0], handle[1], plan["cruise"]), yaw=math.pi / 2, speed=cfg.speed)

        direction = -1.0 if opening else 1.0
        return [
            lambda w: SetGripper(width=cfg.open_width),
            over_handle,
            lambda w: move(plan["handle"], speed=cfg.slow),
            lambda w: Grasp(object_id=f"{did}_handle"),
            lambda w: move(plan["handle"] + np.array([direction * travel, 0.0, 0.0]), speed=cfg.slow),
            lambda w: Release(width=cfg.open_width),
            lambda w: move((w.robot.ee_pose.position[0], w.robot.ee_pose.position[1], plan["cruise"]), speed=cfg.speed),
        ]

    # ---- pouring, rotating, pushing ---------------------------------------------------------
    def pour(self, oid: str, container: str, angle: float) -> list[Step]:
        """Hold the object beside the container's axis and tilt it toward the container."""
        cfg = self.cfg
        plan: dict = {}

        def over(world: World):
            c, held = world.get(container), world.get(oid)
            ee = np.asarray(world.robot.ee_pose.position)
            obj_h = held.size[2] if held else 0.1
            side = 1.0 if c.pose.position[1] < ee[1] else -1.0  # stand on the side facing the arm
            x, y = c.pose.position[0], c.pose.position[1] + side * cfg.pour_offset
            plan["sign"] = side
            plan["over"] = (x, y, top(c) + obj_h / 2 + 0.06)
            return move(plan["over"], speed=cfg.slow)

        return [
            over,
            lambda w: Tilt(angle=plan["sign"] * angle, axis=(1.0, 0.0, 0.0), speed=1.0),
            lambda w: Tilt(angle=-plan["sign"] * angle, axis=(1.0, 0.0, 0.0), speed=1.5),
        ]

    def rotate_held(self, angle: float) -> list[Step]:
        return [lambda w: RotateWrist(angle=angle, relative=True)]

    def push(self, oid: str, direction, distance: float) -> list[Step]:
        cfg = self.cfg
        d = np.asarray(direction, dtype=float)
        d = d / (np.linalg.norm(d) or 1.0)
        plan: dict = {}

        def behind(world: World):
            obj = world.get(oid)
            p = np.asarray(obj.pose.position, dtype=float)
            reach = 0.5 * max(obj.size[:2]) + cfg.push_gap + 0.01
            start = p - d * reach
            start[2] = bottom(obj) + min(0.03, obj.size[2] / 2)
            plan["start"] = start
            plan["cruise"] = cruise_height(world, cfg)
            return move((start[0], start[1], plan["cruise"]), yaw=math.atan2(d[1], d[0]), speed=cfg.speed)

        return [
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
