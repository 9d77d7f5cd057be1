"""What the command server (node.py) needs from a world: the backend interface.

The server owns the protocol (validation, ids, preemption, the life cycle, limits, stop, the
teleop dead man, what robot/state says and when); a backend owns the world. MuJoCo is one
(mujoco_backend.py), the kinematic world another (kinematic_backend.py); a real arm's driver is a
third: implement this, pass tests/test_robot_conformance.py, and the server is unchanged.

The arm part (``arm``: joint state, EE pose, gripper, pad contacts, attach/release, joint servo
targets that a planned trajectory or a teleop servo writes every control cycle) is a
``primitives.Arm``; the rest is below.
"""
from __future__ import annotations

from typing import Protocol

from schemas.scene import BodyState, SimGeometry, SimLinks

from . import primitives as prim


class Backend(Protocol):
    arm: prim.Arm
    control_dt: float  # s of world time per control cycle
    step_count: int  # physics steps so far (SimState.step)

    @property
    def time(self) -> float:
        """World time (s): the clock of every output."""

    def step(self) -> None:
        """Advance the world one control cycle (the server has just written the arm's targets)."""

    def bodies(self) -> list[BodyState]:
        """Every object of the scene as sim/state reports it."""

    def joints(self) -> dict[str, float]:
        """Arm, finger and drawer joint positions by name (sim/state)."""

    def geometry(self) -> SimGeometry:
        """Every body's geoms (sim/geometry): the arm's links, the objects, the fixed world (asked
        once per lifetime: the shapes do not change)."""

    def links(self) -> SimLinks:
        """The arm links' world poses now (sim/links)."""

    def body_pose(self, name: str):
        """(position, 3x3 rotation) of an object in the world."""

    def snapshot(self) -> dict:
        """The world as JSON-able data (floats must round-trip exactly)."""

    def restore(self, snap: dict) -> None:
        """Carry on from ``snapshot()``'s data, the arm holding still where it is."""

    def close(self) -> None:
        """Finish what the backend writes (a video)."""


def make_backend(kind: str, cfg) -> Backend:
    """The backend a sim_robot setting names (``backend: mujoco|kinematic``)."""
    from .scene_builder import build

    scene = build(cfg.scene, cfg.seed)
    if kind == "kinematic":
        from .kinematic_backend import KinematicBackend

        return KinematicBackend(scene, cfg)
    from .mujoco_backend import MujocoBackend

    return MujocoBackend(scene, cfg)
