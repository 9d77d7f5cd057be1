"""The MuJoCo backend: the Panda model stepped at 2 ms under 100 Hz joint position servos, objects
as free bodies, grasps as friction plus a weld switched on when both pads touch one object."""
from __future__ import annotations

from typing import Optional

import mujoco
import numpy as np

from schemas.base import Pose
from schemas.domain import domain
from schemas.scene import BodyState, SimGeometry, SimLinks

from . import geometry, panda
from . import primitives as prim
from .scene_builder import Scene, drawer_travel


class MujocoArm(prim.Arm):
    """The simulated arm's servos, gripper, pad contacts and grasp weld in MuJoCo's model/data."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, graspable: list[str],
                 vel_scale: float = 0.8, brake_torque_scale: float = 4.0) -> None:
        super().__init__(vel_scale)
        self.m, self.d = model, data
        self.jq = np.array([model.jnt_qposadr[model.joint(j).id] for j in panda.JOINTS])
        self.jv = np.array([model.jnt_dofadr[model.joint(j).id] for j in panda.JOINTS])
        self.fq = np.array([model.jnt_qposadr[model.joint(f).id] for f in panda.FINGERS])
        self.fv = np.array([model.jnt_dofadr[model.joint(f).id] for f in panda.FINGERS])
        self.act = np.array([model.actuator(f"act{i + 1}").id for i in range(7)])
        self.fact = np.array([model.actuator(f).id for f in panda.FINGERS])
        self.kv_over_kp = np.array(panda.KV, float) / np.array(panda.KP, float)
        self.site = model.site("ee").id
        self.hand = model.body("hand").id
        self.pads = {model.geom(f"{f}_pad").id: i for i, f in enumerate(panda.FINGERS)}
        self.graspable = {model.body(n).id: n for n in graspable}
        self.welds = {n: model.equality(f"grip_{n}").id for n in graspable}
        self.default_force = float(model.actuator_forcerange[self.fact[0], 1])
        self.torque_limits = model.actuator_forcerange[self.act].copy()
        self.brake_limits = self.torque_limits * brake_torque_scale
        self.braked = False
        self._ready()

    def q(self) -> np.ndarray:
        return self.d.qpos[self.jq].copy()

    def dq(self) -> np.ndarray:
        return self.d.qvel[self.jv].copy()

    def width(self) -> float:
        return float(self.d.qpos[self.fq].sum())

    def finger_speed(self) -> float:
        return float(np.abs(self.d.qvel[self.fv]).max())

    def ee(self) -> tuple[np.ndarray, np.ndarray]:
        return self.d.site_xpos[self.site].copy(), self.d.site_xmat[self.site].reshape(3, 3).copy()

    def _servo(self, q: np.ndarray, dq: np.ndarray) -> None:
        self.d.ctrl[self.act] = q + self.kv_over_kp * dq

    def brakes(self, engaged: bool) -> None:
        """A stopped arm holds with up to ``brake_torque_scale`` x its joint torque limits, as
        engaged brakes hold a real one. Why: a servo held at its torque limit is integrated
        explicitly (MuJoCo's implicit step treats a clamped force as constant), and where a joint's
        inertia is low (joint 1 of a folded arm, ~0.3 kg m^2) KV x timestep / inertia exceeds 2, the
        explicit limit: a hold entered at 0.3 rad/s then chatters between +-87 N m every step and
        never settles. Unclamped, the damping is implicit and the arm is still within a cycle."""
        if engaged != self.braked:
            self.braked = engaged
            self.m.actuator_forcerange[self.act] = self.brake_limits if engaged else self.torque_limits

    def set_gripper(self, width: float, force: Optional[float] = None) -> None:
        self.grip_target = float(np.clip(width, 0.0, panda.MAX_WIDTH))
        f = self.default_force if force is None else float(force)
        self.m.actuator_forcerange[self.fact] = (-f, f)
        self.d.ctrl[self.fact] = self.grip_target / 2

    def pad_contacts(self) -> tuple[set[str], set[str]]:
        left, right = set(), set()
        d, gb = self.d, self.m.geom_bodyid
        for i in range(d.ncon):
            c = d.contact[i]
            for a, b in ((c.geom1, c.geom2), (c.geom2, c.geom1)):
                side = self.pads.get(a)
                if side is not None:
                    name = self.graspable.get(int(gb[b]))
                    if name:
                        (left if side == 0 else right).add(name)
        return left, right

    def weld(self, name: str) -> None:
        m, d = self.m, self.d
        eq = self.welds[name]
        b1, b2 = self.hand, m.body(name).id
        # relpose = pose of body2 in body1's frame; anchor at body2's origin (in body2's frame)
        R1 = d.xmat[b1].reshape(3, 3)
        relpos = R1.T @ (d.xpos[b2] - d.xpos[b1])
        q1inv = np.zeros(4)
        mujoco.mju_negQuat(q1inv, d.xquat[b1])
        relq = np.zeros(4)
        mujoco.mju_mulQuat(relq, q1inv, d.xquat[b2])
        m.eq_data[eq, 0:3] = 0.0
        m.eq_data[eq, 3:6] = relpos
        m.eq_data[eq, 6:10] = relq
        m.eq_data[eq, 10] = 1.0
        d.eq_active[eq] = 1
        self.held = name

    def unweld(self) -> None:
        if self.held is not None:
            self.d.eq_active[self.welds[self.held]] = 0
        self.held = None


class MujocoBackend:
    """The MuJoCo world of a scene (the Backend interface, backend.py)."""

    _STATE = mujoco.mjtState.mjSTATE_INTEGRATION

    def __init__(self, scene: Scene, cfg) -> None:
        self.scene = scene
        self.model = m = mujoco.MjModel.from_xml_string(scene.xml)
        self.data = d = mujoco.MjData(m)
        self.n_sub = max(1, int(round(1.0 / (cfg.control_hz * m.opt.timestep))))
        self.control_dt = self.n_sub * m.opt.timestep
        self.step_count = 0
        self._init_state()
        graspable = [o.id for o in scene.objects if domain().kind(o.kind).graspable]
        self.arm = MujocoArm(m, d, graspable, vel_scale=cfg.vel_scale, brake_torque_scale=cfg.brake_torque_scale)
        self.arm.set_gripper(panda.MAX_WIDTH, cfg.grip_force)
        self.arm.set_arm(self.arm.q())
        self._bodies = [(o.id, o.kind, m.body(o.id).id, tuple(o.size)) for o in scene.objects]
        self._drawers = {n: (m.jnt_qposadr[m.joint(n).id], float(m.jnt_range[m.joint(n).id, 1]))
                         for n in scene.drawers}
        self.recorder = None
        if cfg.video:
            from .render import VideoRecorder

            self.recorder = VideoRecorder(m, d, cfg.video, cfg.video_camera, cfg.video_fps, *cfg.video_size)

    def _init_state(self) -> None:
        m, d = self.model, self.data
        q0 = np.array(self.scene.robot_q if self.scene.robot_q else panda.READY, float)
        for j, v in zip(panda.JOINTS, q0):
            d.qpos[m.jnt_qposadr[m.joint(j).id]] = v
        for f in panda.FINGERS:
            d.qpos[m.jnt_qposadr[m.joint(f).id]] = panda.MAX_WIDTH / 2
        for o in self.scene.objects:
            if o.id in self.scene.drawers:
                d.qpos[m.jnt_qposadr[m.joint(o.id).id]] = float(o.extra.get("open", 0.0)) * drawer_travel(o)
        mujoco.mj_forward(m, d)

    @property
    def time(self) -> float:
        return float(self.data.time)

    def step(self) -> None:
        mujoco.mj_step(self.model, self.data, self.n_sub)
        self.step_count += self.n_sub
        if self.recorder is not None:
            self.recorder.maybe_capture(self.data.time)

    def body_pose(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        b = self.model.body(name).id
        return self.data.xpos[b].copy(), self.data.xmat[b].reshape(3, 3).copy()

    def bodies(self) -> list[BodyState]:
        d = self.data
        out = []
        vel = np.zeros(6)
        for name, kind, b, size in self._bodies:
            mujoco.mj_objectVelocity(self.model, d, mujoco.mjtObj.mjOBJ_BODY, b, vel, 0)
            q = d.xquat[b]
            out.append(BodyState(name=name, kind=kind, size=size,
                                 pose=Pose(position=tuple(d.xpos[b].tolist()),
                                           orientation=(float(q[1]), float(q[2]), float(q[3]), float(q[0]))),
                                 linear_velocity=tuple(vel[3:].tolist()),
                                 open_fraction=(float(d.qpos[self._drawers[name][0]]) / self._drawers[name][1]
                                                if name in self._drawers else None)))
        return out

    def geometry(self) -> SimGeometry:
        return geometry.sim_geometry(self.model, self.data, [o.id for o in self.scene.objects], self.time)

    def links(self) -> SimLinks:
        return geometry.link_poses(self.model, self.data, self.time, self.step_count)

    def joints(self) -> dict[str, float]:
        d = self.data
        joints = {j: float(v) for j, v in zip(panda.JOINTS, self.arm.q())}
        for f, a in zip(panda.FINGERS, self.arm.fq):
            joints[f] = float(d.qpos[a])
        for n, (adr, _) in self._drawers.items():
            joints[n] = float(d.qpos[adr])
        return joints

    def snapshot(self) -> dict:
        m, d, arm = self.model, self.data, self.arm
        state = np.empty(mujoco.mj_stateSize(m, self._STATE))
        mujoco.mj_getState(m, d, state, self._STATE)
        return dict(state=state.tolist(), eq_data=m.eq_data.tolist(), force=m.actuator_forcerange[arm.fact].tolist(),
                    held=arm.held, grip_target=arm.grip_target, step_count=self.step_count)

    def restore(self, snap: dict) -> None:
        m, d, arm = self.model, self.data, self.arm
        mujoco.mj_setState(m, d, np.asarray(snap["state"], float), self._STATE)
        m.eq_data[:] = np.asarray(snap["eq_data"], float)
        m.actuator_forcerange[arm.fact] = np.asarray(snap["force"], float)
        mujoco.mj_forward(m, d)
        arm.held = snap["held"]
        arm.grip_target = float(snap["grip_target"])
        arm.hold()  # no trajectory survives a restart: hold still where the arm is
        self.step_count = int(snap["step_count"])

    def close(self) -> None:
        if self.recorder is not None:
            self.recorder.close()
            self.recorder = None
