"""The kinematic backend: no physics. The joints are exactly where the trajectory commands them
(a perfect servo), objects are rigid boxes that stay where they
are put, a grasped object is attached to the hand and released where it is, and a released
object drops straight down onto what is below it (the table, another object's top, a container's
floor). No rendering, no contacts beyond those, so a scenario runs several times faster than on
MuJoCo (``gesturebot bench backends``).

What it reproduces in the simplest faithful way instead of physics:
- Grasp: the fingers close until both touch the object between them (its extent across the
  closing axis, the object centred between the pads as closing fingers centre it). A drawer is
  grasped by its handle bar, a bowl by its wall (it is wider than the gripper).
- Drawer: while its handle is grasped the tray slides with the hand along its axis (-x), clamped to
  its travel; objects in the tray move with it.
- Contents: objects resting on or in another object move with it (beads in a carried mug).
  Pouring: when a held container turns past 90 degrees from upright, its contents fall out at its
  mouth onto whatever is below.
- Push: closed fingers moving into an object at their height shove it along ahead of them.
Not reproduced: collisions of the arm with the world (nothing blocks a motion), friction,
toppling, beads rolling, fingers pushed apart by an object the gripper lands on.
"""
from __future__ import annotations

import math
from typing import Optional

import mujoco
import numpy as np

from schemas.base import Pose
from schemas.domain import domain
from schemas.scene import BodyState, SimGeometry, SimLinks

from . import geometry, panda
from . import primitives as prim
from .ik import mat_to_quat
from .scene_builder import Scene, drawer_travel

PAD_HALF_X = 0.011  # pad half-width along the EE x axis (m)
PAD_Z = (-panda.PAD_HALF_HEIGHT, panda.HAND_OFFSET - 0.062)  # pads' span along the EE z axis (m)
POUR_COS = 0.0  # a held container whose up axis points below horizontal pours out


def _yaw_mat(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _extent(R: np.ndarray, half: np.ndarray, axis: np.ndarray) -> float:
    """Half extent of a box (rotation R, half sizes) along a unit world axis."""
    return float(np.abs(axis @ R) @ half)


class Body:
    """A rigid object: pose, extents, what it rests on."""

    def __init__(self, name: str, kind: str, size, pos, R) -> None:
        self.name, self.kind = name, kind
        self.spec = domain().kind(kind)
        self.size = tuple(float(s) for s in size)
        self.half = np.asarray(self.size) / 2
        self.pos, self.R = np.asarray(pos, float), np.asarray(R, float)
        self.support: Optional[str] = None  # the body it rests on or in (None: the table)
        self.velocity = np.zeros(3)
        self._quat: tuple = (None, None)  # (R, its quaternion): pos and R are replaced, never changed in place

    def orientation(self) -> tuple[float, float, float, float]:
        """The quaternion of R, computed again only when R was replaced (most bodies rest)."""
        if self._quat[0] is not self.R:
            self._quat = (self.R, mat_to_quat(self.R))
        return self._quat[1]

    def grip_boxes(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """(centre in the body frame, half extents) of the parts fingers can close on."""
        sx, sy, sz = self.half
        drawer = self.spec.drawer
        if drawer is not None:  # the handle bar in front (-x) of the tray
            return [(np.array([-sx - drawer.handle_standoff, 0.0, sz + drawer.handle_drop]), np.array([0.006, 0.05, 0.006]))]
        if self.spec.grasp.at == "rim":  # wider than the gripper: its walls
            w = self.spec.container.wall / 2
            return [(np.array([sgn * (sx - w), 0.0, 0.0]), np.array([w, sy / 2, sz])) for sgn in (1, -1)] + \
                   [(np.array([0.0, sgn * (sy - w), 0.0]), np.array([sx / 2, w, sz])) for sgn in (1, -1)]
        return [(np.zeros(3), self.half.copy())]


class KinematicArm(prim.Arm):
    """Joints that follow their commanded targets exactly (target plus feed-forward velocity over
    the cycle); a gripper that closes until the object between its pads stops it."""

    def __init__(self, world: "KinematicBackend", q0, vel_scale: float) -> None:
        super().__init__(vel_scale)
        self.world = world
        self._q = np.asarray(q0, float).copy()
        self._dq = np.zeros(7)
        self._width = panda.MAX_WIDTH
        self._finger_speed = 0.0
        self.grip_target = panda.MAX_WIDTH
        self.blocker: Optional[str] = None  # the object the closed fingers rest on
        self._ee = self.ik.fk(self._q)  # the EE pose of _q (it changes only in step and restore)
        self._ready()

    def q(self) -> np.ndarray:
        return self._q.copy()

    def dq(self) -> np.ndarray:
        return self._dq.copy()

    def width(self) -> float:
        return self._width

    def finger_speed(self) -> float:
        return self._finger_speed

    def ee(self) -> tuple[np.ndarray, np.ndarray]:
        return self._ee[0].copy(), self._ee[1].copy()

    def move_to(self, q: np.ndarray, dq: np.ndarray) -> None:
        self._q, self._dq = q, dq
        self._ee = self.ik.fk(q)

    def _servo(self, q: np.ndarray, dq: np.ndarray) -> None:
        pass  # read at the next step: the joints go exactly there

    def set_gripper(self, width: float, force: Optional[float] = None) -> None:
        self.grip_target = float(np.clip(width, 0.0, panda.MAX_WIDTH))

    def pad_contacts(self) -> tuple[set[str], set[str]]:
        both = {self.blocker} if self.blocker is not None else set()
        return both, set(both)

    def weld(self, name: str) -> None:
        self.world.attach(name)
        self.held = name

    def unweld(self) -> None:
        if self.held is not None:
            self.world.detach(self.held)
        self.held = None

    def step(self, dt: float) -> None:
        """The joints to their commanded targets; the fingers to theirs or to the object in between."""
        # the target plus its feed-forward over the cycle: where the trajectory is at the cycle's end
        self.move_to(np.minimum(np.maximum(self.q_des + self.dq_des * dt, panda.Q_MIN), panda.Q_MAX), self.dq_des.copy())
        target, self.blocker = self.grip_target, None
        if target < self._width:
            found = self.world.between_fingers(self._width)
            if found is not None and found[1] >= target:
                self.blocker, target = found
        self._finger_speed = abs(target - self._width) / 2 / dt
        self._width = target


class KinematicBackend:
    """A world of rigid boxes moved only by the arm (the Backend interface, backend.py)."""

    def __init__(self, scene: Scene, cfg) -> None:
        self.scene = scene
        self.control_dt = 1.0 / cfg.control_hz
        self.step_count = 0
        self._time = 0.0
        self.bodies_by_name: dict[str, Body] = {}
        self.drawers: dict[str, dict] = {}  # name -> closed position, travel, opening (m)
        for o in scene.objects:
            b = Body(o.id, o.kind, o.size, o.pos, _yaw_mat(o.yaw))
            if o.id in scene.drawers:
                travel = drawer_travel(o)
                self.drawers[o.id] = {"closed": b.pos.copy(), "travel": travel,
                                      "open": float(o.extra.get("open", 0.0)) * travel}
                b.pos = self._drawer_pos(o.id)
            b.support = o.extra.get("in") or o.extra.get("on")
            self.bodies_by_name[o.id] = b
        q0 = np.array(scene.robot_q if scene.robot_q else panda.READY, float)
        self.arm = KinematicArm(self, q0, cfg.vel_scale)
        self._grip_rel: Optional[tuple[np.ndarray, np.ndarray]] = None  # held body in the EE frame
        self._grip_x0 = 0.0  # EE x and drawer opening when a drawer's handle was grasped
        self._open0 = 0.0
        self._poser = geometry.ArmPoser()

    @property
    def time(self) -> float:
        return self._time

    # --- the world ---------------------------------------------------------------------------
    def _drawer_pos(self, name: str) -> np.ndarray:
        d = self.drawers[name]
        return d["closed"] + np.array([-d["open"], 0.0, 0.0])

    def _dependents(self, name: str) -> list[Body]:
        """Bodies resting on or in ``name``, and theirs, and so on."""
        resting: dict[str, list[Body]] = {}
        for b in self.bodies_by_name.values():
            if b.support is not None:
                resting.setdefault(b.support, []).append(b)
        out, todo = [], [name]
        while todo:
            for b in resting.get(todo.pop(), ()):
                if b not in out:
                    out.append(b)
                    todo.append(b.name)
        return out

    def _move(self, body: Body, pos: np.ndarray, R: np.ndarray) -> None:
        """Move a body rigidly, what rests on it along."""
        T_R = R @ body.R.T
        for dep in self._dependents(body.name):
            dep.pos = pos + T_R @ (dep.pos - body.pos)
            dep.R = T_R @ dep.R
        body.pos, body.R = pos, R

    def between_fingers(self, width: float) -> Optional[tuple[str, float]]:
        """(object, opening at which both pads touch it) for the object between the open pads."""
        p, R = self.arm.ee()
        ax, ay, az = R[:, 0], R[:, 1], R[:, 2]
        best = None
        for b in self.bodies_by_name.values():
            if not b.spec.graspable or b.name == self.arm.held:
                continue
            for centre, half in b.grip_boxes():
                c = b.pos + b.R @ centre
                local = R.T @ (c - p)
                ex, ey, ez = (_extent(b.R, half, a) for a in (ax, ay, az))
                if abs(local[0]) > ex + PAD_HALF_X or local[2] - ez > PAD_Z[1] or local[2] + ez < PAD_Z[0]:
                    continue
                need = 2 * ey  # the closing pads centre the object between them
                if abs(local[1]) - ey < width / 2 and need <= width + 1e-9 and (best is None or need > best[1]):
                    best = (b.name, need, local[1] * ay)
        if best is None:
            return None
        name, need, offset = best
        body = self.bodies_by_name[name]
        if not body.spec.fixed:
            self._move(body, body.pos - offset, body.R)
        return name, need

    def attach(self, name: str) -> None:
        p, R = self.arm.ee()
        b = self.bodies_by_name[name]
        b.support = None
        self._grip_rel = (R.T @ (b.pos - p), R.T @ b.R)
        if name in self.drawers:
            self._grip_x0, self._open0 = float(p[0]), self.drawers[name]["open"]

    def detach(self, name: str) -> None:
        self._grip_rel = None
        if name not in self.drawers:
            self._settle(self.bodies_by_name[name])

    def _surface_under(self, xy, bottom: float, skip: set[str]) -> tuple[float, Optional[str]]:
        """The highest surface below ``bottom`` under ``xy``: (height, the body it belongs to)."""
        best, on = 0.0, None
        for other in self.bodies_by_name.values():
            if other.name in skip or not other.spec.graspable:  # beads roll off: nothing rests on them
                continue
            d = np.abs(np.asarray(xy) - other.pos[:2])
            hx = _extent(other.R, other.half, np.array([1.0, 0, 0]))
            hy = _extent(other.R, other.half, np.array([0, 1.0, 0]))
            if d[0] > hx or d[1] > hy:
                continue
            base = other.pos[2] - other.half[2]
            top = base + other.spec.container.floor if other.spec.container else other.pos[2] + other.half[2]
            if top <= bottom + 0.01 and top > best:
                best, on = top, other.name
        return best, on

    def _settle(self, body: Body) -> None:
        """Drop straight down onto whatever is below (objects resting on it come along)."""
        ez = _extent(body.R, body.half, np.array([0, 0, 1.0]))
        skip = {body.name, self.arm.held} | {d.name for d in self._dependents(body.name)}  # nothing rests on the hand
        z, body.support = self._surface_under(body.pos[:2], body.pos[2] - ez, skip)
        self._move(body, np.array([body.pos[0], body.pos[1], z + ez]), body.R)

    def _pour(self, holder: Body) -> None:
        """Contents fall out at the mouth of a container turned past horizontal."""
        mouth = holder.pos + holder.R[:, 2] * holder.half[2]
        for k, dep in enumerate(self._dependents(holder.name)):
            dep.support = None
            a = 2 * math.pi * k / 7
            dep.pos = mouth + 0.004 * np.array([math.cos(a), math.sin(a), 0.0])
            self._settle(dep)

    def _push(self, before: np.ndarray) -> None:
        """Closed fingers moving into an object at their height push it ahead of them."""
        if self.arm.width() > 0.01:  # open fingers push nothing (most cycles: checked first)
            return
        p, R = self.arm.ee()
        move = (p - before) * np.array([1.0, 1.0, 0.0])
        dist = float(np.linalg.norm(move))
        if dist < 1e-9:
            return
        u = move / dist
        for b in self.bodies_by_name.values():
            if b.name == self.arm.held or b.spec.fixed or b.support is not None:
                continue
            if not b.pos[2] - b.half[2] - 0.005 < p[2] + PAD_Z[0] < b.pos[2] + b.half[2]:
                continue
            rel = p[:2] - b.pos[:2]
            along = float(rel @ u[:2])  # the fingers' front along the push, from the object's centre
            reach = _extent(b.R, b.half, u) + PAD_HALF_X
            side = abs(float(rel @ np.array([-u[1], u[0]])))
            if side < _extent(b.R, b.half, np.array([-u[1], u[0], 0.0])) + PAD_HALF_X and -reach < along < 0:
                self._move(b, b.pos + u * (along + reach), b.R)

    def step(self) -> None:
        dt = self.control_dt
        before = {n: b.pos for n, b in self.bodies_by_name.items()}  # replaced when moved, never changed in place
        ee_before = self.arm._ee[0]  # not kept past this step: no copy
        self.arm.step(dt)
        held = self.arm.held
        if held is not None and self._grip_rel is not None:
            p, R = self.arm.ee()
            b = self.bodies_by_name[held]
            if held in self.drawers:  # the tray slides with the hand along its axis, within its travel
                d = self.drawers[held]
                d["open"] = float(np.clip(self._open0 + self._grip_x0 - p[0], 0.0, d["travel"]))
                self._move(b, self._drawer_pos(held), b.R)
            else:
                rel_p, rel_R = self._grip_rel
                self._move(b, p + R @ rel_p, R @ rel_R)
                if b.spec.container and b.R[2, 2] < POUR_COS:
                    self._pour(b)
        self._push(ee_before)
        for n, b in self.bodies_by_name.items():
            if b.pos is not before[n]:
                b.velocity = (b.pos - before[n]) / dt
            elif b.velocity.any():  # came to rest this cycle
                b.velocity = np.zeros(3)
        self._time += dt
        self.step_count += 1

    # --- outputs -----------------------------------------------------------------------------
    def body_pose(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        b = self.bodies_by_name[name]
        return b.pos.copy(), b.R.copy()

    def bodies(self) -> list[BodyState]:
        out = []
        for b in self.bodies_by_name.values():
            d = self.drawers.get(b.name)
            out.append(BodyState(name=b.name, kind=b.kind, size=b.size,
                                 pose=Pose(position=tuple(b.pos.tolist()), orientation=b.orientation()),
                                 linear_velocity=tuple(b.velocity.tolist()),
                                 open_fraction=None if d is None else d["open"] / d["travel"]))
        return out

    def geometry(self) -> SimGeometry:
        """The geoms of the scene's MuJoCo model (built for this, never stepped): the same shapes the
        MuJoCo backend simulates, drawn at this world's poses."""
        m = mujoco.MjModel.from_xml_string(self.scene.xml)
        d = mujoco.MjData(m)
        mujoco.mj_kinematics(m, d)
        return geometry.sim_geometry(m, d, list(self.bodies_by_name), self._time)

    def links(self) -> SimLinks:
        return self._poser.links(self.arm.q(), self.arm.width(), self._time, self.step_count)

    def joints(self) -> dict[str, float]:
        joints = {j: float(v) for j, v in zip(panda.JOINTS, self.arm.q())}
        for f in panda.FINGERS:
            joints[f] = self.arm.width() / 2
        for n, d in self.drawers.items():
            joints[n] = d["open"]
        return joints

    # --- restarts ----------------------------------------------------------------------------
    def snapshot(self) -> dict:
        arm = self.arm
        return dict(time=self._time, step_count=self.step_count, q=arm.q().tolist(), width=arm.width(),
                    grip_target=arm.grip_target, held=arm.held,
                    grip_rel=None if self._grip_rel is None else [v.tolist() for v in self._grip_rel],
                    grip_x0=self._grip_x0, open0=self._open0,
                    bodies={n: [b.pos.tolist(), b.R.tolist(), b.support] for n, b in self.bodies_by_name.items()},
                    drawers={n: d["open"] for n, d in self.drawers.items()})

    def restore(self, snap: dict) -> None:
        arm = self.arm
        self._time, self.step_count = float(snap["time"]), int(snap["step_count"])
        arm.move_to(np.asarray(snap["q"], float), np.zeros(7))
        arm._width = float(snap["width"])
        arm.grip_target, arm.held = float(snap["grip_target"]), snap["held"]
        rel = snap["grip_rel"]
        self._grip_rel = None if rel is None else (np.asarray(rel[0], float), np.asarray(rel[1], float))
        self._grip_x0, self._open0 = float(snap["grip_x0"]), float(snap["open0"])
        for n, (pos, R, support) in snap["bodies"].items():
            b = self.bodies_by_name[n]
            b.pos, b.R, b.support = np.asarray(pos, float), np.asarray(R, float), support
        for n, v in snap["drawers"].items():
            self.drawers[n]["open"] = float(v)
        arm.hold()

    def close(self) -> None:
        pass
