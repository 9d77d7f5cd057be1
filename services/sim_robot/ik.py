"""Damped-least-squares inverse kinematics of the arm, on an arm-only MuJoCo model.

``ArmIK.solve`` iterates dq = J^T (J J^T + lambda^2 I)^-1 e with ``mj_jacSite`` at the EE site, plus a
null-space pull toward the ready posture (keeps the elbow up and away from joint limits), and clamps
every iterate inside the joint limits (with a small margin). About 0.05-0.1 ms per iteration.
Rotation helpers use matrices; quaternions on the bus are (x, y, z, w), MuJoCo's are (w, x, y, z).
"""
from __future__ import annotations

import math
from typing import Optional

import mujoco
import numpy as np

from . import panda


def quat_to_mat(q_xyzw) -> np.ndarray:
    x, y, z, w = q_xyzw
    out = np.zeros(9)
    mujoco.mju_quat2Mat(out, np.array([w, x, y, z], dtype=float))
    return out.reshape(3, 3)


def mat_to_quat(R: np.ndarray) -> tuple[float, float, float, float]:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.asarray(R, dtype=float).reshape(9))
    if q[0] < 0:
        q = -q
    return (float(q[1]), float(q[2]), float(q[3]), float(q[0]))


def axis_angle(axis, angle: float) -> np.ndarray:
    """Rotation matrix about a unit ``axis`` by ``angle``."""
    a = np.asarray(axis, dtype=float)
    a = a / (np.linalg.norm(a) or 1.0)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


def rot_error(R_target: np.ndarray, R: np.ndarray) -> np.ndarray:
    """World-frame rotation vector taking R to R_target."""
    Re = R_target @ R.T
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, Re.reshape(9))
    v = np.zeros(3)
    mujoco.mju_quat2Vel(v, q, 1.0)
    return v


def rot_angle(R_a: np.ndarray, R_b: np.ndarray) -> float:
    return float(np.linalg.norm(rot_error(R_a, R_b)))


def slerp_mat(R0: np.ndarray, R1: np.ndarray, s: float) -> np.ndarray:
    v = rot_error(R1, R0)
    ang = np.linalg.norm(v)
    if ang < 1e-9:
        return R1.copy()
    return axis_angle(v / ang, ang * s) @ R0


class ArmIK:
    """IK for the 7 arm joints of ``panda.arm_only_xml()``."""

    def __init__(self, damping: float = 0.03, null_gain: float = 0.3, margin: float = 0.02) -> None:
        self.model = mujoco.MjModel.from_xml_string(panda.arm_only_xml())
        self.data = mujoco.MjData(self.model)
        self.site = self.model.site("ee").id
        self.damping = damping
        self.null_gain = null_gain
        self.max_null_step = 0.01  # rad per iteration: posture drifts gently, never jumps
        self.lo = panda.Q_MIN + margin
        self.hi = panda.Q_MAX - margin
        self._jp = np.zeros((3, self.model.nv))
        self._jr = np.zeros((3, self.model.nv))
        self._j6 = np.zeros((6, 7))   # the arm's rows of [jp; jr], and of jp alone
        self._jp7 = np.zeros((3, 7))
        self._damped = {n: (damping ** 2) * np.eye(n) for n in (3, 6)}
        self._eye7 = np.eye(7)
        self.rest = panda.READY.copy()

    def fk(self, q) -> tuple[np.ndarray, np.ndarray]:
        self.data.qpos[:7] = q
        mujoco.mj_kinematics(self.model, self.data)
        return self.data.site_xpos[self.site].copy(), self.data.site_xmat[self.site].reshape(3, 3).copy()

    def solve(self, pos, R: Optional[np.ndarray], q0, iters: int = 60, tol_pos: float = 2e-4,
              tol_rot: float = 2e-3, rest: Optional[np.ndarray] = None) -> tuple[np.ndarray, bool, float, float]:
        """Joint angles reaching (pos, R) from ``q0``: (q, converged, position error m, angle error rad).
        ``R`` None solves position only."""
        m, d = self.model, self.data
        q = np.clip(np.array(q0, dtype=float), self.lo, self.hi)
        rest = self.rest if rest is None else rest
        pos = np.asarray(pos, dtype=float)
        site_xpos, site_xmat = d.site_xpos[self.site], d.site_xmat[self.site].reshape(3, 3)
        J = self._j6 if R is not None else self._jp7
        damped = self._damped[J.shape[0]]
        ep = er = float("inf")
        # norms as sqrt(x.dot(x)) and clips as min(max()): numpy's own arithmetic, without its
        # per-call overhead (a plan runs some thousand iterations)
        for it in range(iters):
            d.qpos[:7] = q
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            e_pos = pos - site_xpos
            ep = math.sqrt(e_pos.dot(e_pos))
            if R is not None:
                e_rot = rot_error(R, site_xmat)
                er = math.sqrt(e_rot.dot(e_rot))
            else:
                e_rot, er = None, 0.0
            if ep < tol_pos and er < tol_rot:
                return q, True, ep, er
            mujoco.mj_jacSite(m, d, self._jp, self._jr, self.site)
            J[:3] = self._jp[:, :7]
            if R is not None:
                J[3:] = self._jr[:, :7]
                e = np.concatenate([e_pos, e_rot])
            else:
                e = e_pos
            # limit the Cartesian step so far targets converge along a sane path
            norm = math.sqrt(e.dot(e))
            if norm > 0.1:
                e = e * (0.1 / norm)
            JJt = J @ J.T + damped
            dq = J.T @ np.linalg.solve(JJt, e)
            if it < iters // 3:  # posture pull first, then polish the task error alone
                J_pinv = J.T @ np.linalg.inv(JJt)
                dn = (self._eye7 - J_pinv @ J) @ (self.null_gain * (rest - q))
                nn = math.sqrt(dn.dot(dn))
                dq += dn * (min(1.0, self.max_null_step / nn) if nn > 0 else 0.0)
            q = np.minimum(np.maximum(q + dq, self.lo), self.hi)
        return q, False, ep, er
