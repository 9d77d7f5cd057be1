"""The world's geometry as the bus carries it, read from a MuJoCo model: ``sim/geometry`` (every
body's geoms in its own frame, sent now and then) and ``sim/links`` (the arm links' world poses).

A viewer draws the geoms at the poses it is sent, so what it shows is what the simulator simulates;
it keeps no kinematics of its own. Meshes and ellipsoids go as their bounding boxes, planes (the
floor) not at all.
"""
from __future__ import annotations

import mujoco
import numpy as np

from schemas.base import Pose
from schemas.scene import BodyGeometry, Geom, SimGeometry, SimLinks

from . import panda

_G = mujoco.mjtGeom
SHAPES = {_G.mjGEOM_BOX: "box", _G.mjGEOM_SPHERE: "sphere", _G.mjGEOM_CAPSULE: "capsule",
          _G.mjGEOM_CYLINDER: "cylinder", _G.mjGEOM_MESH: "box", _G.mjGEOM_ELLIPSOID: "box"}
BOUNDED = (_G.mjGEOM_MESH, _G.mjGEOM_ELLIPSOID)  # sent as the box of their axis-aligned bounds


def pose_of(pos, quat_wxyz) -> Pose:
    """A bus Pose from a MuJoCo position and (w, x, y, z) quaternion."""
    w, x, y, z = (float(v) for v in quat_wxyz)
    return Pose(position=tuple(float(v) for v in pos), orientation=(x, y, z, w))


def body_geoms(m: mujoco.MjModel, body: int) -> list[Geom]:
    """The drawable geoms of one body, in its frame."""
    out = []
    for g in np.flatnonzero(m.geom_bodyid == body):
        kind = int(m.geom_type[g])
        if kind not in SHAPES:
            continue
        pos, size = m.geom_pos[g].copy(), m.geom_size[g].copy()
        if kind in BOUNDED:  # geom_aabb: centre and half extents in the geom's frame
            R = np.zeros(9)
            mujoco.mju_quat2Mat(R, m.geom_quat[g])
            pos = pos + R.reshape(3, 3) @ m.geom_aabb[g, :3]
            size = m.geom_aabb[g, 3:].copy()
        out.append(Geom(shape=SHAPES[kind], size=tuple(float(v) for v in size), pose=pose_of(pos, m.geom_quat[g]),
                        rgba=colour(m, g)))
    return out


def colour(m: mujoco.MjModel, g: int) -> tuple:
    """The colour the simulator renders a geom in: its material's (times its texture's mean colour,
    as a checkered table is drawn in one colour), else its own rgba."""
    mat = m.geom_matid[g]
    if mat < 0:
        return tuple(float(v) for v in m.geom_rgba[g])
    rgba = m.mat_rgba[mat].copy()
    tex = m.mat_texid[mat, mujoco.mjtTextureRole.mjTEXROLE_RGB]
    if tex >= 0:
        n = m.tex_width[tex] * m.tex_height[tex] * m.tex_nchannel[tex]
        pixels = m.tex_data[m.tex_adr[tex]:m.tex_adr[tex] + n].reshape(-1, m.tex_nchannel[tex])
        rgba[:3] *= pixels[:, :3].mean(axis=0) / 255.0
    return tuple(float(v) for v in rgba)


def sim_geometry(m: mujoco.MjModel, d: mujoco.MjData, objects: list[str], stamp: float = 0.0) -> SimGeometry:
    """Every body with geoms: arm links, the named scene objects, and bodies welded to the world
    (posed where ``d``'s kinematics put them); moving bodies that are neither are left out."""
    links, wanted = set(panda.LINKS), set(objects)
    bodies = []
    for b in range(m.nbody):
        name = m.body(b).name or "world"
        geoms = body_geoms(m, b)
        if not geoms:
            continue
        if name in links:
            bodies.append(BodyGeometry(name=name, frame="link", geoms=geoms))
        elif name in wanted:
            bodies.append(BodyGeometry(name=name, frame="object", geoms=geoms))
        elif m.body_weldid[b] == 0:
            bodies.append(BodyGeometry(name=name, frame="fixed", geoms=geoms, pose=pose_of(d.xpos[b], d.xquat[b])))
    return SimGeometry(stamp=stamp, bodies=bodies)


def link_poses(m: mujoco.MjModel, d: mujoco.MjData, stamp: float, step: int) -> SimLinks:
    """The arm links' world poses as ``d``'s kinematics have them."""
    return SimLinks(stamp=stamp, step=step,
                    poses={n: pose_of(d.xpos[b], d.xquat[b]) for n in panda.LINKS for b in [m.body(n).id]})


class ArmPoser:
    """Link poses of an arm that only has joint angles (the kinematic backend): its own copy of the
    arm-only model, set to (q, gripper width) and run through forward kinematics."""

    def __init__(self) -> None:
        self.model = mujoco.MjModel.from_xml_string(panda.arm_only_xml())
        self.data = mujoco.MjData(self.model)
        self.jq = [self.model.jnt_qposadr[self.model.joint(j).id] for j in panda.JOINTS]
        self.fq = [self.model.jnt_qposadr[self.model.joint(f).id] for f in panda.FINGERS]

    def links(self, q, width: float, stamp: float, step: int) -> SimLinks:
        self.data.qpos[self.jq] = q
        self.data.qpos[self.fq] = width / 2
        mujoco.mj_kinematics(self.model, self.data)
        return link_poses(self.model, self.data, stamp, step)
