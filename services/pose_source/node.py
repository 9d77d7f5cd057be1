"""pose_source: what a pose estimator would report, from the simulator's ground truth.

In: sim/state. Out: scene/objects (SceneObjects) at ``rate_hz`` of sim time.

Per object: id, kind, size, pose and semantic state, computed geometrically from the *perceived*
poses (after faults), like a real estimator's downstream logic would:
  * inside: the object's centre lies within the container's inner footprint (a circle for a round
    container, its rectangle in its own frame otherwise: a drawer's tray) and between its floor and
    1 cm above its rim;
  * on_top_of / below: the object's bottom is within ``stack_tol_m`` of another's top and its
    centre is over the other's footprint (not for objects inside a container);
  * contains / occupied / full: a container's contents; full when the load (one per object, granular
    contents such as beads count 1/``beads_per_unit``) reaches its capacity;
Kinds and their properties (container, capacity, wall, round, fixed, granular) come from the domain
catalogue (schemas/domain.py).
  * open_fraction: a drawer's slide, 0 closed .. 1 open; held: the object in the gripper.
Faults (seeded): position jitter (m, per axis), yaw jitter (deg), missed detections (per object per
frame), ghosts (an object that is not there, for ``ghost_frames`` frames, low confidence).

Adapter point for an external estimator (CosyPose, FoundationPose...): turn its detections into
``SceneObject``s (id, kind, pose, size) and call ``annotate(objects, held)``; publish the result on
scene/objects. See README.md.
"""
from __future__ import annotations

import math
from typing import Optional

import msgspec
import numpy as np

from runtime.geometry import quat_to_matrix
from runtime.node import Node, on
from schemas.base import Pose
from schemas.domain import ObjectKind, domain, kinds_where
from schemas.scene import ObjectState, SceneObject, SceneObjects, SimState


class PoseSourceConfig(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    seed: int = 0
    rate_hz: float = 30.0  # scene/objects per second of sim time (0: one per sim/state)
    jitter_m: float = 0.0  # std dev of position noise, per axis
    jitter_deg: float = 0.0  # std dev of yaw noise
    miss_rate: float = 0.0  # probability an object is missing from a frame
    ghost_rate: float = 0.0  # probability per frame that a ghost appears
    ghost_frames: int = 5  # frames a ghost persists
    ghost_kinds: list[ObjectKind] = msgspec.field(default_factory=lambda: ["cube", "soup_can", "mug"])
    hide_kinds: list[ObjectKind] = msgspec.field(default_factory=lambda: list(kinds_where(granular=True)))  # not reported
    stack_tol_m: float = 0.015
    beads_per_unit: int = 6  # beads that fill one object's worth of a container
    capacity: dict[ObjectKind, int] = {}  # override the catalogue's capacities per kind

    def __post_init__(self) -> None:
        for name in ("miss_rate", "ghost_rate"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"{name} must be in 0..1, got {v}")
        if self.jitter_m < 0 or self.jitter_deg < 0 or self.rate_hz < 0:
            raise ValueError("jitter and rate must be >= 0")


def _yaw_quat(q, dyaw: float) -> tuple:
    """Rotate quaternion (x, y, z, w) by dyaw about world z."""
    cz, sz = math.cos(dyaw / 2), math.sin(dyaw / 2)
    x, y, z, w = q
    # (0, 0, sz, cz) * q
    return (cz * x - sz * y, cz * y + sz * x, cz * z + sz * w, cz * w - sz * z)


class _Geo:
    """An object's world-frame geometry for the semantic tests."""

    def __init__(self, o: SceneObject) -> None:
        self.o = o
        self.p = np.array(o.pose.position, float)
        self.R = quat_to_matrix(o.pose.orientation)
        half = np.asarray(o.size, float) / 2
        self.half = np.abs(self.R) @ half  # world AABB half extents
        self.bottom, self.top = self.p[2] - self.half[2], self.p[2] + self.half[2]

    def over(self, xy, margin: float = 0.0) -> bool:
        """Is the world point xy over this object's footprint (in its own frame)?"""
        local = self.R.T @ np.array([xy[0] - self.p[0], xy[1] - self.p[1], 0.0])
        h = np.asarray(self.o.size) / 2
        return abs(local[0]) <= h[0] + margin and abs(local[1]) <= h[1] + margin

    def holds(self, other: "_Geo", wall: float) -> bool:
        """Is ``other``'s centre inside this container?"""
        c = other.p
        if not (self.bottom - 0.005 < c[2] < self.top + 0.01):
            return False
        if domain().kind(self.o.kind).round:
            r = self.o.size[0] / 2 - wall
            return float(np.hypot(c[0] - self.p[0], c[1] - self.p[1])) < r
        return self.over(c[:2], -wall)


def annotate(objects: list[SceneObject], held: Optional[str] = None, stack_tol: float = 0.015,
             capacity: Optional[dict[str, int]] = None, beads_per_unit: int = 6,
             hidden: Optional[list[SceneObject]] = None) -> list[SceneObject]:
    """Semantic state of each object from poses and sizes alone (the estimator adapter point).

    ``hidden`` are detections that count as contents but are not reported (beads)."""
    kinds = {o.kind: domain().kind(o.kind) for o in objects + (hidden or [])}  # an unknown kind: named
    caps = {k: domain().kind(k).container.capacity for k in kinds_where(container=True)} | (capacity or {})
    geos = [_Geo(o) for o in objects]
    extra = [_Geo(o) for o in (hidden or [])]
    states = {g.o.id: ObjectState() for g in geos}
    load = {g.o.id: 0.0 for g in geos}
    for c in geos:
        walls = kinds[c.o.kind].container
        if walls is None:
            continue
        for g in geos + extra:
            if g is c or g.o.id == held or not c.holds(g, walls.wall):
                continue
            if kinds[g.o.kind].granular:
                load[c.o.id] += 1.0 / beads_per_unit
            else:
                if states[g.o.id].inside is not None:  # nested: keep the smaller container
                    continue
                states[g.o.id].inside = c.o.id
                states[c.o.id].contains.append(g.o.id)
                load[c.o.id] += 1.0
    for a in geos:
        if states[a.o.id].inside is not None or a.o.id == held or kinds[a.o.kind].fixed:
            continue
        best = None
        for b in geos:
            if b is a or b.o.id == held or kinds[b.o.kind].fixed:
                continue
            if abs(a.bottom - b.top) < stack_tol and b.over(a.p[:2], 0.005):
                if best is None or b.top > best.top:
                    best = b
        if best is not None:
            states[a.o.id].on_top_of = best.o.id
            states[best.o.id].below.append(a.o.id)
    out = []
    for g in geos:
        st = states[g.o.id]
        if kinds[g.o.kind].container:
            st.occupied = load[g.o.id] > 0
            st.full = load[g.o.id] >= caps.get(g.o.kind, 1) - 1e-9
        st.held = g.o.id == held
        if kinds[g.o.kind].drawer:
            st.open_fraction = g.o.state.open_fraction
        out.append(msgspec.structs.replace(g.o, state=st))
    return out


class PoseSourceNode(Node):
    name = "pose_source"
    publishes = ("scene/objects",)

    def __init__(self, config: Optional[PoseSourceConfig] = None) -> None:
        self.cfg = config or PoseSourceConfig()
        self.rng = np.random.default_rng(self.cfg.seed)
        self.seq = 0
        self.next_t: Optional[float] = None
        self.ghosts: list[tuple[SceneObject, int]] = []
        self.n_ghosts = 0

    @on("sim/state")
    def on_sim(self, msg: SimState) -> list:
        period = 1.0 / self.cfg.rate_hz if self.cfg.rate_hz > 0 else 0.0
        if self.next_t is not None and msg.stamp + period + 1e-9 < self.next_t - period:
            self.next_t = None   # time went backwards (a restarted simulator, a bad stamp): start over
        if self.next_t is not None and msg.stamp + 1e-9 < self.next_t:
            return []
        self.next_t = msg.stamp + period if self.next_t is None or period == 0 else max(self.next_t + period, msg.stamp)
        return [("scene/objects", self.perceive(msg))]

    def perceive(self, msg: SimState) -> SceneObjects:
        cfg, rng = self.cfg, self.rng
        seen, hidden = [], []
        for b in msg.bodies:
            pos = np.array(b.pose.position, float)
            quat = b.pose.orientation
            if cfg.jitter_m > 0:
                pos = pos + rng.normal(0.0, cfg.jitter_m, 3)
            if cfg.jitter_deg > 0:
                quat = _yaw_quat(quat, math.radians(rng.normal(0.0, cfg.jitter_deg)))
            obj = SceneObject(id=b.name, kind=b.kind, size=b.size,
                              pose=Pose(position=tuple(pos.tolist()), orientation=tuple(float(v) for v in quat)),
                              state=ObjectState(open_fraction=b.open_fraction),
                              confidence=1.0 if cfg.jitter_m == 0 else float(np.clip(rng.normal(0.95, 0.02), 0, 1)))
            if b.kind in cfg.hide_kinds:
                hidden.append(obj)
                continue
            if cfg.miss_rate > 0 and rng.random() < cfg.miss_rate:
                continue
            seen.append(obj)
        if cfg.ghost_rate > 0 and rng.random() < cfg.ghost_rate:
            self.ghosts.append((self._ghost(), cfg.ghost_frames))
        seen += [g for g, _ in self.ghosts]
        self.ghosts = [(g, n - 1) for g, n in self.ghosts if n > 1]
        objects = annotate(seen, msg.grasped, cfg.stack_tol_m, cfg.capacity, cfg.beads_per_unit, hidden)
        self.seq += 1
        return SceneObjects(stamp=msg.stamp, seq=self.seq, objects=objects)

    def _ghost(self) -> SceneObject:
        self.n_ghosts += 1
        kind = str(self.rng.choice(self.cfg.ghost_kinds))
        size = domain().kind(kind).size
        x, y = self.rng.uniform(0.30, 0.80), self.rng.uniform(-0.40, 0.40)
        return SceneObject(id=f"ghost{self.n_ghosts}", kind=kind, size=size,
                           pose=Pose(position=(float(x), float(y), size[2] / 2)),
                           confidence=float(self.rng.uniform(0.3, 0.6)))


NODE = PoseSourceNode
CONFIG = PoseSourceConfig
