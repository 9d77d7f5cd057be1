"""The world as simulated (sim/state) and as perceived (scene/objects)."""
from __future__ import annotations

from typing import Optional

import msgspec

from .base import Finite, Message, Pose, Record, Vec3


class BodyState(Record):
    """A body of the simulated world: name, kind (e.g. soup_can, bowl, drawer), pose, size (m,
    axis-aligned extents in the body frame), velocity (m/s); ``open_fraction`` 0 closed .. 1 open
    for articulated bodies (drawers), None otherwise."""

    name: str
    kind: str
    pose: Pose
    size: Vec3
    linear_velocity: Vec3 = (0.0, 0.0, 0.0)
    open_fraction: Optional[Finite] = None


class SimState(Message, kw_only=True):
    """Ground truth of the simulator; also the run's clock in simulation (``stamp`` = sim time)."""

    step: int
    bodies: list[BodyState] = []
    joints: dict[str, Finite] = {}
    grasped: Optional[str] = None
    real_time_factor: Finite = 0.0
    seed: int = 0


class ObjectState(Record):
    """Semantic state of an object. Fields that do not apply keep their defaults.

    ``open_fraction``: 0 closed .. 1 open (drawers); ``contains``: ids inside this container;
    ``inside``: the container this object is in; ``on_top_of``: the object it rests on;
    ``below``: objects resting on it; ``occupied``: a container holding something; ``full``: no
    room left; ``held``: in the robot's gripper."""

    open_fraction: Optional[Finite] = None
    contains: list[str] = []
    inside: Optional[str] = None
    on_top_of: Optional[str] = None
    below: list[str] = []
    occupied: bool = False
    full: bool = False
    held: bool = False


class SceneObject(Record):
    """One perceived object: id, kind, pose and size (m, world frame), semantic state, detection
    confidence (0..1)."""

    id: str
    kind: str
    pose: Pose
    size: Vec3
    state: ObjectState = msgspec.field(default_factory=ObjectState)
    confidence: Finite = 1.0


class SceneObjects(Message, kw_only=True):
    """Everything the perception source believes is on the table at ``stamp``."""

    seq: int = 0
    objects: list[SceneObject] = []
