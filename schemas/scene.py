"""The world as simulated (sim/state) and as perceived (scene/objects)."""
from __future__ import annotations

from typing import Literal, Optional

import msgspec

from .base import Finite, Message, Pose, Record, Vec3
from .domain import ObjectKind


class BodyState(Record):
    """A body of the simulated world: name, kind (e.g. soup_can, bowl, drawer), pose, size (m,
    axis-aligned extents in the body frame), velocity (m/s); ``open_fraction`` 0 closed .. 1 open
    for articulated bodies (drawers), None otherwise."""

    name: str
    kind: ObjectKind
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


class Geom(Record):
    """One primitive of a body's geometry, in the body's frame: ``size`` is MuJoCo's (box: half
    extents; sphere: radius; capsule and cylinder: radius and half length along the local z axis;
    unused entries 0); a mesh is sent as the box that bounds it. ``rgba`` 0..1."""

    shape: Literal["box", "sphere", "capsule", "cylinder"]
    size: Vec3
    pose: Pose = msgspec.field(default_factory=Pose)
    rgba: tuple[Finite, Finite, Finite, Finite] = (0.7, 0.7, 0.7, 1.0)


class BodyGeometry(Record):
    """The geoms of one body and where its pose comes from: ``link`` an arm link (sim/links),
    ``object`` a scene object (its pose in sim/state or scene/objects, by name), ``fixed`` a body
    that never moves (the table, a drawer's housing: ``pose`` is its world pose)."""

    name: str
    frame: Literal["link", "object", "fixed"]
    geoms: list[Geom] = []
    pose: Pose = msgspec.field(default_factory=Pose)


class SimGeometry(Message, kw_only=True):
    """What the simulated world looks like (sim/geometry): every body's geoms. It never changes
    during a run; the simulator repeats it every few seconds so that a viewer opened later has it."""

    bodies: list[BodyGeometry] = []


class SimLinks(Message, kw_only=True):
    """Where each arm link is (sim/links): world poses by link name, at ``stamp`` (sim time)."""

    step: int = 0
    poses: dict[str, Pose] = {}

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
    kind: ObjectKind
    pose: Pose
    size: Vec3
    state: ObjectState = msgspec.field(default_factory=ObjectState)
    confidence: Finite = 1.0


class SceneObjects(Message, kw_only=True):
    """Everything the perception source believes is on the table at ``stamp``."""

    seq: int = 0
    objects: list[SceneObject] = []
