"""A scripted client of the robot command protocol, for tests, the benchmark and demos.

It talks to an in-process SimRobotNode only through RobotCommand messages and reads the world only
from sim/state (SimState), i.e. what any client on the bus could do. The grasp planning here is the
simple geometric kind an executor does (top-down over the object's centre, fingers across its
narrow side; side grasps for pouring); it is a test client, not part of the driver.
"""
from __future__ import annotations

import math
import time
from typing import Optional

import numpy as np

from schemas.domain import domain
from schemas.robot import (CommandStatus, Grasp, Home, MoveTo, Operation, Push, Release, RotateWrist,
                           SetGripper, Tilt)
from schemas.scene import BodyState

from .ik import axis_angle, mat_to_quat, quat_to_mat
from .node import SimRobotNode
from .panda import MAX_WIDTH

DOWN = np.eye(3)
# gripper pointing along +y (approach from the -y side), fingers closing along world x
SIDE_PLUS_Y = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, -1.0], [-1.0, 0.0, 0.0]])


def down(yaw: float = 0.0) -> tuple:
    """Top-down EE orientation turned by ``yaw`` about world z, as an (x, y, z, w) quaternion."""
    return mat_to_quat(axis_angle((0, 0, 1), yaw))


class StepFailed(AssertionError):
    def __init__(self, op: Operation, status: CommandStatus) -> None:
        super().__init__(f"{type(op).__name__} -> {status.state}: {status.reason}")
        self.op, self.status = op, status


class Client:
    """Pick, place, open drawers... composed from protocol commands; raises StepFailed."""

    def __init__(self, node: SimRobotNode, speed: float = 0.35, slow: float = 0.12) -> None:
        self.node, self.speed, self.slow = node, speed, slow
        self.log: list[tuple[str, CommandStatus, float, float]] = []  # op, status, sim s, wall s
        self.hold_offset = 0.0  # EE z minus held object's centre z

    def do(self, op: Operation, timeout: float = 20.0) -> CommandStatus:
        t0, w0 = self.node.time, time.perf_counter()  # wall time only for the benchmark's log
        st = self.node.execute(op, timeout)
        self.log.append((type(op).__name__, st, self.node.time - t0, time.perf_counter() - w0))
        if st.state != "succeeded":
            raise StepFailed(op, st)
        return st

    # --- perception (sim/state, as a bus client sees it) ---------------------------------------
    def body(self, name: str) -> BodyState:
        return next(b for b in self.node.sim_state().bodies if b.name == name)

    def pos(self, name: str) -> np.ndarray:
        return np.array(self.body(name).pose.position)

    def yaw(self, name: str) -> float:
        R = quat_to_mat(self.body(name).pose.orientation)
        return math.atan2(R[1, 0], R[0, 0])

    def ee(self) -> np.ndarray:
        return np.array(self.node.robot_state().ee_pose.position)

    # --- skills --------------------------------------------------------------------------------
    def move(self, xyz, orientation=None, speed: Optional[float] = None) -> CommandStatus:
        return self.do(MoveTo(position=tuple(float(v) for v in xyz), orientation=orientation,
                              speed=speed or self.speed))

    def pick(self, name: str, lift: float = 0.22, approach: float = 0.10) -> None:
        """Top-down pick: over the object, down to grip its upper part, grasp, lift."""
        b = self.body(name)
        p = np.array(b.pose.position)
        sx, sy, sz = b.size
        yaw = self.yaw(name)
        if sy > sx:  # fingers across the narrow side
            yaw += math.pi / 2
        yaw = (yaw + math.pi / 2) % math.pi - math.pi / 2  # the gripper is symmetric
        if domain().kind(b.kind).round:  # any yaw closes on it
            yaw = 0.0
        q = down(yaw)
        top = p[2] + sz / 2
        grip_z = max(top - min(0.025, sz / 2), 0.022)
        self.do(SetGripper(width=MAX_WIDTH))
        self.move((p[0], p[1], top + approach), q)
        self.move((p[0], p[1], grip_z), q, self.slow)
        self.do(Grasp(object_id=name))
        self.hold_offset = self.ee()[2] - self.pos(name)[2]
        self.move((p[0], p[1], max(lift, top + 0.08)))

    def place(self, xyz_centre, release_width: float = MAX_WIDTH, retreat: float = 0.10,
              orientation=None) -> None:
        """Carry the held object so its centre ends at ``xyz_centre``, release, retreat upward."""
        x, y, z = xyz_centre
        ee_z = z + self.hold_offset
        here = self.ee()
        travel_z = max(here[2], ee_z + 0.08)
        self.move((x, y, travel_z), orientation)
        self.move((x, y, ee_z), orientation, self.slow)
        self.do(Release(width=release_width))
        self.move((x, y, ee_z + retreat))

    def put_in(self, name: str, container: str, drop: float = 0.015) -> None:
        """Pick ``name`` and put it into ``container`` (centre over the container, just above its floor)."""
        self.pick(name)
        c, obj = self.body(container), self.body(name)
        cp = np.array(c.pose.position)
        floor = cp[2] - c.size[2] / 2 + 0.008
        self.place((cp[0], cp[1], floor + obj.size[2] / 2 + drop))

    def stack_on(self, name: str, base: str, drop: float = 0.004) -> None:
        self.pick(name)
        bp, b, obj = self.pos(base), self.body(base), self.body(name)
        self.place((bp[0], bp[1], bp[2] + b.size[2] / 2 + obj.size[2] / 2 + drop))

    def home(self) -> None:
        self.do(Home())

    # --- task skills used by the tests and the benchmark ----------------------------------------
    def handle(self, drawer: str) -> np.ndarray:
        """Centre of a drawer's handle bar: in front (-x) of the tray by its standoff, at its rim."""
        b = self.body(drawer)
        standoff = domain().kind(b.kind).drawer.handle_standoff
        return np.array(b.pose.position) + np.array([-b.size[0] / 2 - standoff, 0.0, b.size[2] / 2])

    def slide_drawer(self, drawer: str, distance: float) -> None:
        """Grasp the handle (fingers along x), pull (-) or push (+) along x, let go, back off up."""
        q = down(math.pi / 2)
        h = self.handle(drawer)
        self.do(SetGripper(width=0.04))
        self.move(h + [0, 0, 0.08], q)
        self.move(h, q, self.slow)
        self.do(Grasp(object_id=drawer))
        self.move(h + [distance, 0, 0], q, 0.1)
        self.do(Release(width=0.04))
        self.move(h + [distance, 0, 0.10], q)

    def open_drawer(self, drawer: str, fraction: float = 0.97) -> None:
        self.slide_drawer(drawer, -self.travel(drawer) * (fraction - (self.body(drawer).open_fraction or 0.0)))

    def close_drawer(self, drawer: str) -> None:
        self.slide_drawer(drawer, self.travel(drawer) * (self.body(drawer).open_fraction or 0.0) + 0.003)

    def travel(self, drawer: str) -> float:
        return domain().kind(self.body(drawer).kind).drawer.travel

    def put_in_drawer(self, name: str, drawer: str) -> None:
        """Into the open part of the tray (its front half, which sticks out of the housing)."""
        self.pick(name)
        d, obj = self.body(drawer), self.body(name)
        dp = np.array(d.pose.position)
        floor = dp[2] - d.size[2] / 2 + 0.006
        self.place((dp[0] - 0.03, dp[1], floor + obj.size[2] / 2 + 0.006))

    def pour(self, container: str, target: str, angle: float = 2.1, over: float = 0.06,
             height: float = 0.17) -> None:
        """Side grasp (approach +y), lift, hold beside the target (+x of it), tilt toward -x, tilt back."""
        m, b = self.pos(container), self.pos(target)
        q = mat_to_quat(SIDE_PLUS_Y)
        z = m[2] + 0.0125
        self.do(SetGripper(width=MAX_WIDTH))
        self.move((m[0], m[1] - 0.12, z), q)
        self.move((m[0], m[1], z), q, self.slow)
        self.do(Grasp(object_id=container))
        self.move((m[0], m[1], 0.25), q)
        self.move((b[0] + over, b[1], height), q)
        self.do(Tilt(angle=-angle, axis=(0.0, 1.0, 0.0), speed=1.0))
        self.node.advance(1.0)
        self.do(Tilt(angle=angle, axis=(0.0, 1.0, 0.0), speed=1.0))

    def push_by(self, name: str, direction, distance: float, height: float = 0.03) -> None:
        """Closed fingers behind the object, then Push so the object moves ``distance``."""
        d = np.asarray(direction, float)
        d = d / np.linalg.norm(d)
        b = self.body(name)
        p = np.array(b.pose.position)
        reach = max(b.size[0], b.size[1]) / 2  # object face behind its centre (axis-aligned push)
        start = p - d * (reach + 0.03)
        self.do(SetGripper(width=0.0))
        self.move((start[0], start[1], height + 0.08))
        self.move((start[0], start[1], height), None, self.slow)
        finger = 0.011  # closed fingers' half-extent along the push
        gap = 0.03 - finger
        self.do(Push(direction=tuple(d), distance=distance + gap, speed=0.1))
        self.move(self.ee() + [0, 0, 0.08])

    def rotate_held(self, name: str, angle: float = math.pi) -> None:
        """Pick, turn the last joint by ``angle``, put it back where it was."""
        p0 = self.pos(name)
        self.pick(name)
        self.do(RotateWrist(angle=angle))
        self.place(p0 + [0, 0, 0.004])

    def grasp_rim(self, bowl: str) -> None:
        """A bowl is wider than the gripper: take it by the wall on its +x side."""
        b = self.body(bowl)
        p = np.array(b.pose.position)
        r, top = b.size[0] / 2 - 0.003, p[2] + b.size[2] / 2
        q = down(math.pi / 2)
        self.do(SetGripper(width=0.05))
        self.move((p[0] + r, p[1], top + 0.08), q)
        self.move((p[0] + r, p[1], top - 0.012), q, self.slow)
        self.do(Grasp(object_id=bowl))
        self.hold_offset = self.ee()[2] - self.pos(bowl)[2]
        self.move((p[0] + r, p[1], 0.2), q)

    def swap(self, a: str, bowl: str, spare_xy=(0.40, 0.0)) -> None:
        """Swap an object and a bowl through a free spot."""
        pa, pb = self.pos(a), self.pos(bowl)
        self.pick(a)
        self.place((spare_xy[0], spare_xy[1], pa[2] + 0.004))
        self.grasp_rim(bowl)
        r = self.body(bowl).size[0] / 2 - 0.003
        self.place((pa[0] + r, pa[1], pb[2] + 0.004), orientation=down(math.pi / 2))
        self.pick(a)
        self.place((pb[0], pb[1], pa[2] + 0.004))
