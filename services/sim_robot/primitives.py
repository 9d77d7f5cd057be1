"""The arm controller and the motion primitives (small state machines run every control cycle).

``Arm`` is the arm as a motion sees it: a backend (mujoco_backend.py, kinematic_backend.py) gives
joint servo targets (with velocity feed-forward), the gripper, pad contacts and the grasp; the
planning here is shared. A ``Motion`` is planned before it moves (IK over the whole
path, so an unreachable target fails before the arm moves; the planned path then goes through the
arm's ``path_check``, the workspace and joint limits) and then stepped each control cycle until it
returns a terminal (state, reason). ``start`` is cheap (it runs when the command arrives: the
gripper acts at once); a trajectory is planned at its first step, so a command preempted before
its first control cycle is never planned, and planning gives way to a waiting stop
(``arm.interrupted``).

Trajectories: Cartesian moves sample the straight line (5 mm / 3 deg per sample), solve IK along
it warm-started, then time the joint path with a minimum-jerk profile whose duration makes the peak
EE speed <= the requested speed and every joint's peak speed <= ``vel_scale`` x its limit.
"""
from __future__ import annotations

import math
from typing import Callable, Optional

import numpy as np

from . import panda
from .ik import ArmIK, axis_angle, rot_angle, slerp_mat

MINJERK_PEAK = 1.875  # peak of ds/dtau for s = 10t^3 - 15t^4 + 6t^5


def minjerk(tau: float) -> tuple[float, float]:
    tau = min(max(tau, 0.0), 1.0)
    return (10 * tau ** 3 - 15 * tau ** 4 + 6 * tau ** 5,
            30 * tau ** 2 - 60 * tau ** 3 + 30 * tau ** 4)


class PlanError(Exception):
    """A command that cannot be executed (the reason goes into CommandStatus.reason)."""


class Refused(PlanError):
    """A planned path outside the limits: the command is refused before the arm moves."""


class Interrupted(Exception):
    """Planning abandoned because a stop is waiting (the stop preempts the command anyway)."""


def _never() -> bool:
    return False


def _any_path(qs: np.ndarray, joint_space: bool) -> str:
    return ""


class Arm:
    """The arm as the motions see it. A backend provides the state and actuation below (joint
    servo targets, the gripper, pad contacts, attaching a held object); the planning on top of
    them (IK along a path, timing, limits) is the same for every backend."""

    def __init__(self, vel_scale: float = 0.8) -> None:
        self.ik = ArmIK()
        self.vel_scale = vel_scale
        self.held: Optional[str] = None
        self.interrupted: Callable[[], bool] = _never  # true while a stop waits: planning gives way
        self.path_check: Callable[[np.ndarray, bool], str] = _any_path  # why a planned path may not run
        self.stop_bound: Callable[["Trajectory"], None] = lambda traj: None  # slows it so a stop ends inside

    def _ready(self) -> None:
        """Commanded state = measured state (a backend calls this once its world exists)."""
        self.q_des = self.q().copy()
        self.dq_des = np.zeros(7)
        self.grip_target = self.width()

    # --- state (the backend's) ---------------------------------------------------------------
    def q(self) -> np.ndarray:
        raise NotImplementedError

    def dq(self) -> np.ndarray:
        raise NotImplementedError

    def width(self) -> float:
        raise NotImplementedError

    def finger_speed(self) -> float:
        raise NotImplementedError

    def ee(self) -> tuple[np.ndarray, np.ndarray]:
        """(position, 3x3 rotation) of the EE point, measured."""
        raise NotImplementedError

    def pad_contacts(self) -> tuple[set[str], set[str]]:
        """Names of graspable bodies touching the left and the right pad."""
        raise NotImplementedError

    # --- commands ----------------------------------------------------------------------------
    def set_arm(self, q: np.ndarray, dq: Optional[np.ndarray] = None) -> None:
        self.brakes(False)  # the arm is driven again
        self.q_des = np.clip(q, panda.Q_MIN, panda.Q_MAX)
        self.dq_des = np.zeros(7) if dq is None else dq
        self._servo(self.q_des, self.dq_des)

    def brakes(self, engaged: bool) -> None:
        """Engage (or release) the joint brakes of a stopped arm (the backend's; none by default:
        a servo that tracks exactly, like the kinematic world's, needs none)."""

    def _servo(self, q: np.ndarray, dq: np.ndarray) -> None:
        """Drive the joints toward ``q`` with velocity feed-forward ``dq`` (the backend's)."""
        raise NotImplementedError

    def hold(self) -> None:
        """Hold the arm where it is now (Stop, failures)."""
        self.set_arm(self.q())

    def set_gripper(self, width: float, force: Optional[float] = None) -> None:
        raise NotImplementedError

    def weld(self, name: str) -> None:
        """Attach ``name`` rigidly to the hand at their current relative pose."""
        raise NotImplementedError

    def unweld(self) -> None:
        raise NotImplementedError

    # --- planning ----------------------------------------------------------------------------
    def plan_line(self, pose_fn: Callable[[float], tuple[np.ndarray, np.ndarray]], length: float,
                  angle: float, speed: float, ang_speed: float = 1.0) -> "Trajectory":
        """IK along a Cartesian path; PlanError (with the reason) if any sample is out of reach."""
        n = max(2, int(math.ceil(max(length / 0.005, angle / 0.05))))
        qs = [self.q_des.copy()]
        for i in range(1, n + 1):
            if self.interrupted():
                raise Interrupted()
            p, R = pose_fn(i / n)
            q, ok, ep, er = self.ik.solve(p, R, qs[-1], iters=40)
            if not ok and (ep > 1e-3 or er > 1e-2):
                q2, ok2, ep2, er2 = self.ik.solve(p, R, qs[-1], iters=200)
                if ep2 > 1e-3 or er2 > 1e-2:
                    what = "joint limit" if _at_limit(q2) else "out of reach"
                    raise PlanError(f"unreachable: {what} at {np.round(p, 3).tolist()} "
                                    f"({i}/{n} along the path, error {ep2 * 1000:.1f} mm / {math.degrees(er2):.1f} deg)")
                q = q2
            if np.abs(q - qs[-1]).max() > 0.35:
                raise PlanError(f"unreachable: IK jumps near {np.round(p, 3).tolist()} (singularity)")
            qs.append(q)
        qs_arr = np.array(qs)
        T = MINJERK_PEAK * max(length / max(speed, 1e-6), angle / max(ang_speed, 1e-6), 0.05)
        return Trajectory(qs_arr, self._time_for(qs_arr, T))

    def plan_joints(self, q_goal: np.ndarray, speed_scale: float) -> "Trajectory":
        q_goal = np.asarray(q_goal, float)
        if np.any(q_goal < panda.Q_MIN - 1e-6) or np.any(q_goal > panda.Q_MAX + 1e-6):
            bad = [i + 1 for i in range(7) if not panda.Q_MIN[i] <= q_goal[i] <= panda.Q_MAX[i]]
            raise PlanError(f"joint limit: joint(s) {bad} outside their range")
        qs = np.array([self.q_des.copy(), q_goal])
        return Trajectory(qs, self._time_for(qs, 0.05, speed_scale), joint_space=True)

    def _time_for(self, qs: np.ndarray, T: float, scale: Optional[float] = None) -> float:
        """Stretch T so no joint's peak speed exceeds scale x its velocity limit."""
        scale = self.vel_scale if scale is None else min(scale, 1.0)
        n = len(qs) - 1
        dqds = np.abs(np.diff(qs, axis=0)).max(axis=0) * n  # rad per unit path
        T_joint = MINJERK_PEAK * float(np.max(dqds / (panda.V_MAX * scale)))
        return max(T, T_joint, 0.05)


def _at_limit(q: np.ndarray) -> bool:
    return bool(np.any(q <= panda.Q_MIN + 0.03) or np.any(q >= panda.Q_MAX - 0.03))


class Trajectory:
    """A joint path sampled uniformly in path parameter s, timed by minimum jerk over ``duration``."""

    def __init__(self, qs: np.ndarray, duration: float, joint_space: bool = False) -> None:
        self.qs, self.duration = qs, duration
        self.joint_space = joint_space  # straight in joint space between its two samples
        self.n = len(qs) - 1

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        s, ds = minjerk(t / self.duration)
        x = s * self.n
        i = min(int(x), self.n - 1)
        f = x - i
        q = self.qs[i] + f * (self.qs[i + 1] - self.qs[i])
        dq = (self.qs[i + 1] - self.qs[i]) * self.n * ds / self.duration
        return q, dq


Result = Optional[tuple[str, str]]  # None while running, else (state, reason)


class Motion:
    """Base of the primitives: ``start(arm, t)`` once, then ``step(arm, t)`` each control cycle."""

    progress: float = 0.0

    def start(self, arm: Arm, t: float) -> None:
        self.t0 = t

    def step(self, arm: Arm, t: float) -> Result:
        raise NotImplementedError


class FollowTrajectory(Motion):
    """Track a planned trajectory, then settle; fail when the arm is blocked (tracking error)."""

    def __init__(self, plan: Callable[[Arm], Trajectory], goal_tol: float = 0.004,
                 block_tol: float = 0.12, settle_s: float = 1.0) -> None:
        self.plan, self.goal_tol, self.block_tol, self.settle_s = plan, goal_tol, block_tol, settle_s
        self.traj: Optional[Trajectory] = None

    def start(self, arm: Arm, t: float) -> None:
        super().start(arm, t)
        self.traj = None  # planned at the first step: a command preempted before it costs nothing
        self.blocked_since: Optional[float] = None

    def _plan(self, arm: Arm) -> Trajectory:
        traj = self.plan(arm)  # may raise PlanError or Interrupted
        reason = arm.path_check(traj.qs, traj.joint_space)
        if reason:
            raise Refused(reason)
        arm.stop_bound(traj)
        self.goal = traj.qs[-1]
        self.goal_pos, _ = arm.ik.fk(self.goal)
        return traj

    def step(self, arm: Arm, t: float) -> Result:
        if self.traj is None:
            self.traj = self._plan(arm)
        traj = self.traj
        el = t - self.t0
        q_des, dq_des = traj.at(el)
        arm.set_arm(q_des, dq_des if el < traj.duration else None)
        self.progress = min(1.0, el / traj.duration)
        err = float(np.abs(arm.q() - q_des).max())
        if err > self.block_tol:
            self.blocked_since = t if self.blocked_since is None else self.blocked_since
            if t - self.blocked_since > 0.15:
                arm.hold()
                pos, _ = arm.ee()
                return "failed", (f"blocked: tracking error {err:.2f} rad at EE "
                                  f"{np.round(pos, 3).tolist()} (collision?)")
        else:
            self.blocked_since = None
        if el >= traj.duration:
            pos, _ = arm.ee()
            ee_err = float(np.linalg.norm(pos - self.goal_pos))
            if ee_err < self.goal_tol and np.abs(arm.dq()).max() < 0.05:
                return "succeeded", ""
            if el >= traj.duration + self.settle_s:
                if ee_err < 2.5 * self.goal_tol:
                    return "succeeded", f"settled {ee_err * 1000:.1f} mm from the goal"
                arm.hold()
                return "failed", f"timeout: EE {ee_err * 1000:.0f} mm from the goal (blocked?)"
        return None


def move_to(position, R_goal: Optional[np.ndarray], speed: float) -> FollowTrajectory:
    p1 = np.asarray(position, float)

    def plan(arm: Arm) -> Trajectory:
        p0, R0 = arm.ik.fk(arm.q_des)
        R1 = R0 if R_goal is None else R_goal
        length = float(np.linalg.norm(p1 - p0))
        angle = rot_angle(R1, R0)
        return arm.plan_line(lambda s: (p0 + s * (p1 - p0), slerp_mat(R0, R1, s)), length, angle, speed)

    return FollowTrajectory(plan)


def move_joints(q_goal, speed_scale: float) -> FollowTrajectory:
    return FollowTrajectory(lambda arm: arm.plan_joints(np.asarray(q_goal, float), speed_scale))


def tilt(axis, angle: float, speed: float) -> FollowTrajectory:
    def plan(arm: Arm) -> Trajectory:
        p0, R0 = arm.ik.fk(arm.q_des)
        return arm.plan_line(lambda s: (p0, axis_angle(axis, s * angle) @ R0), 0.0, abs(angle), 1.0,
                             ang_speed=speed)

    return FollowTrajectory(plan, block_tol=0.2)


def rotate_wrist(angle: float, relative: bool, speed_scale: float = 0.8) -> FollowTrajectory:
    def plan(arm: Arm) -> Trajectory:
        q = arm.q_des.copy()
        target = q[6] + angle if relative else angle
        lo, hi = panda.Q_MIN[6], panda.Q_MAX[6]
        if not lo <= target <= hi and relative:
            # the same end orientation the other way round
            alt = target - math.copysign(2 * math.pi, angle)
            if lo <= alt <= hi:
                target = alt
        if not lo <= target <= hi:
            raise PlanError(f"joint limit: joint 7 cannot reach {target:.2f} rad (range {lo:.2f}..{hi:.2f})")
        q[6] = target
        return arm.plan_joints(q, speed_scale)

    return FollowTrajectory(plan, block_tol=0.2)


class Brake(Motion):
    """Stop: bring the commanded joint velocity to 0 at up to ``decel_scale`` x the Panda's
    published joint accelerations (a controlled stop; freezing the targets instead makes the servos
    overshoot and creep back for ~0.3 s),
    then hold there. Starts from the measured pose and velocity: a stop never pushes on toward a
    target the arm did not reach (a blocked arm just holds where it is)."""

    A_MAX = np.array([15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0])  # rad/s^2, the Panda's limits

    def __init__(self, decel_scale: float = 2.0) -> None:
        self.a_max = self.A_MAX * decel_scale

    @classmethod
    def stopped_at(cls, q: np.ndarray, dq: np.ndarray, decel_scale: float) -> np.ndarray:
        """Where a stop from ``q`` moving at ``dq`` ends: the ramp's distance, v T / 2."""
        return q + dq * float(np.max(np.abs(dq) / (cls.A_MAX * decel_scale))) / 2

    def start(self, arm: Arm, t: float) -> None:
        super().start(arm, t)
        self.q0, self.v0 = arm.q(), arm.dq()
        self.T = max(float(np.max(np.abs(self.v0) / self.a_max)), 1e-6)

    def step(self, arm: Arm, t: float) -> Result:
        el = min(t - self.t0, self.T)
        frac = el / self.T
        q = self.q0 + self.v0 * (el - el * frac / 2)
        if el >= self.T:
            arm.hold()  # where it is: the servo's lag would otherwise creep on for ~0.1 s
            arm.brakes(True)  # stopped: a torque-limited hold can chatter (MujocoArm.brakes)
            return "succeeded", ""
        arm.set_arm(q, self.v0 * (1 - frac))
        return None


class GripperMove(Motion):
    """Open/close the fingers to a width; done when there or stalled (an object in the way)."""

    def __init__(self, width: float, release: bool = False, timeout: float = 1.5) -> None:
        self.width, self.release, self.timeout = width, release, timeout

    def start(self, arm: Arm, t: float) -> None:
        super().start(arm, t)
        self.w0 = arm.width()
        if self.release or self.width > self.w0 + 0.002:
            arm.unweld()  # opening lets go of whatever is held
        arm.set_gripper(self.width)

    def step(self, arm: Arm, t: float) -> Result:
        el = t - self.t0
        w = arm.width()
        span = abs(self.width - self.w0) or 1.0
        self.progress = float(np.clip(1 - abs(self.width - w) / span, 0.0, 1.0))
        if abs(w - self.width) < 0.002 and arm.finger_speed() < 0.01:
            return "succeeded", ""
        if el > 0.15 and arm.finger_speed() < 0.002:
            if self.release and w >= self.width - 0.005:
                return "succeeded", ""
            return "failed", f"blocked at width {w * 1000:.1f} mm (target {self.width * 1000:.1f} mm)"
        if el > self.timeout:
            return "failed", f"timeout at width {w * 1000:.1f} mm (target {self.width * 1000:.1f} mm)"
        return None


class GraspMotion(Motion):
    """Close with ``force`` until both pads touch the same object; then weld it to the hand."""

    def __init__(self, object_id: Optional[str], force: float, timeout: float = 2.0) -> None:
        self.object_id, self.force, self.timeout = object_id, force, timeout
        self.touching = 0

    def start(self, arm: Arm, t: float) -> None:
        super().start(arm, t)
        arm.unweld()
        self.w0 = max(arm.width(), 1e-3)
        arm.set_gripper(0.0, self.force)

    def step(self, arm: Arm, t: float) -> Result:
        el = t - self.t0
        w = arm.width()
        self.progress = float(np.clip(1 - w / self.w0, 0.0, 0.95))
        left, right = arm.pad_contacts()
        both = left & right
        if both:
            self.touching += 1
            if self.touching >= 3 and arm.finger_speed() < 0.02:
                name = self.object_id if self.object_id in both else sorted(both)[0]
                arm.weld(name)
                if self.object_id is not None and name != self.object_id:
                    return "failed", f"grasped {name!r}, not {self.object_id!r}"
                return "succeeded", ""
        else:
            self.touching = 0
        if w < 0.003 and el > 0.1:
            return "failed", "nothing grasped: the fingers closed on air"
        if el > self.timeout:
            touched = sorted(left | right)
            return "failed", (f"no firm grasp after {self.timeout:.1f} s (touching {touched})" if touched
                              else f"no firm grasp after {self.timeout:.1f} s")
        return None


class Sequence(Motion):
    """Run motions one after another (Push = close the gripper, then a straight line)."""

    def __init__(self, motions: list[Motion], weights: Optional[list[float]] = None) -> None:
        self.motions = motions
        self.weights = weights or [1.0] * len(motions)
        self.i = 0

    def start(self, arm: Arm, t: float) -> None:
        super().start(arm, t)
        self.motions[0].start(arm, t)

    def step(self, arm: Arm, t: float) -> Result:
        cur = self.motions[self.i]
        res = cur.step(arm, t)
        done_w = sum(self.weights[:self.i])
        self.progress = (done_w + self.weights[self.i] * cur.progress) / sum(self.weights)
        if res is None:
            return None
        state, reason = res
        if state != "succeeded" or self.i == len(self.motions) - 1:
            return res
        self.i += 1
        self.motions[self.i].start(arm, t)
        return None


def push(direction, distance: float, speed: float, close: bool) -> Motion:
    d = np.asarray(direction, float).copy()
    d[2] = 0.0
    d /= np.linalg.norm(d)

    def plan(arm: Arm) -> Trajectory:
        p0, R0 = arm.ik.fk(arm.q_des)
        p1 = p0 + d * distance
        return arm.plan_line(lambda s: (p0 + s * (p1 - p0), R0), distance, 0.0, speed)

    line = FollowTrajectory(plan, goal_tol=0.006, block_tol=0.15)
    return Sequence([GripperMove(0.0), line], [0.2, 0.8]) if close else line
