"""The protocol layer's checks, apart from the physics: what a command may ask for, where the arm
may go, and the quick look at wire bytes the adapter needs (is it a stop? whose id is it?).

- ``check_op``: a command's own values (finite, in range) before it is accepted, at arrival.
- ``Limits``: the workspace box of the end-effector point and the joint limits, applied to the
  planned path of every motion before it starts (``path_reason``) and to the measured arm while it
  runs (``watch_reason``). A start that is already outside (after a restart, a collision) may only
  get better: a path is refused if it goes further out than where it starts.
- ``peek``: the id and operation tag of a RobotCommand without validating it (cheap; any thread).
"""
from __future__ import annotations

import math
from typing import Callable, Optional

import msgspec
import numpy as np

from schemas.robot import (Grasp, MoveJoints, MoveTo, Operation, Push, Release, RotateWrist,
                           SetGripper, Tilt)

from . import panda

MAX_TURN = 2 * math.pi  # rad: a Tilt or RotateWrist asks for at most one full turn
MAX_PUSH = 1.5  # m: longer than any straight line inside the workspace box
MAX_GRASP_FORCE = 140.0  # N


def _reals(value, path: str):
    """(field path, number) for every real number inside a command's operation."""
    if isinstance(value, float):
        yield path, value
    elif isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            yield from _reals(v, f"{path}[{i}]")
    elif isinstance(value, msgspec.Struct):
        for name in value.__struct_fields__:
            yield from _reals(getattr(value, name), f"{path}.{name}" if path else name)


def check_op(op: Operation, max_ee_speed: float, max_tilt_speed: float) -> str:
    """Why ``op`` cannot be accepted whatever the arm's state ("" if it can)."""
    for where, x in _reals(op, type(op).__name__):
        if not math.isfinite(x):
            return f"{where} is {x}: every number must be finite"
    if isinstance(op, MoveTo):
        if not 0 < op.speed <= max_ee_speed:
            return f"speed {op.speed} m/s outside (0, {max_ee_speed}] m/s"
        if op.orientation is not None and abs(np.linalg.norm(op.orientation) - 1) > 1e-3:
            return "orientation must be a unit quaternion (x, y, z, w)"
    elif isinstance(op, MoveJoints):
        if len(op.q) != 7:
            return f"MoveJoints needs 7 joint angles, got {len(op.q)}"
        if not 0 < op.speed_scale <= 1:
            return "speed_scale must be in (0, 1]"
        outside = [i + 1 for i, q in enumerate(op.q) if not panda.Q_MIN[i] <= q <= panda.Q_MAX[i]]
        if outside:
            return (f"joint(s) {outside} outside their limits {np.round(panda.Q_MIN, 3).tolist()}.."
                    f"{np.round(panda.Q_MAX, 3).tolist()}")
    elif isinstance(op, (SetGripper, Release)):
        if not 0 <= op.width <= panda.MAX_WIDTH + 1e-9:
            return f"width {op.width} outside 0..{panda.MAX_WIDTH} m"
    elif isinstance(op, Grasp):
        if not 0 < op.force <= MAX_GRASP_FORCE:
            return f"force must be in (0, {MAX_GRASP_FORCE:g}] N"
    elif isinstance(op, Tilt):
        if not 0 < op.speed <= max_tilt_speed or np.linalg.norm(op.axis) < 1e-6:
            return f"tilt needs a non-zero axis and a speed in (0, {max_tilt_speed}] rad/s"
        if abs(op.angle) > MAX_TURN:
            return f"tilt angle {op.angle:.3g} rad beyond one turn ({MAX_TURN:.3f})"
    elif isinstance(op, RotateWrist):
        if abs(op.angle) > MAX_TURN:
            return f"wrist angle {op.angle:.3g} rad beyond one turn ({MAX_TURN:.3f})"
    elif isinstance(op, Push):
        if (not 0 < op.distance <= MAX_PUSH or not 0 < op.speed <= max_ee_speed
                or np.linalg.norm(np.asarray(op.direction)[:2]) < 1e-6):
            return (f"push needs a horizontal direction, a distance in (0, {MAX_PUSH}] m and a speed "
                    f"in (0, {max_ee_speed}] m/s")
    return ""


class Limits:
    """The workspace box of the EE point (world frame) and the joints' ranges less margins."""

    def __init__(self, lo, hi, fk: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]],
                 path_joint_margin: float, path_box_tolerance: float, watch_box_margin: float,
                 watch_joint_margin: float) -> None:
        self.lo, self.hi = np.asarray(lo, float), np.asarray(hi, float)
        self.fk = fk
        self.path_joint_margin = path_joint_margin
        self.path_box_tolerance = path_box_tolerance
        self.watch_box_margin = watch_box_margin
        self.watch_joint_margin = watch_joint_margin
        self.box_text = f"{self.lo.tolist()}..{self.hi.tolist()}"
        self._start: tuple[float, np.ndarray] = (0.0, np.zeros(7))  # excess of the running motion's start

    def box_excess(self, p) -> float:
        """How far (m) ``p`` lies outside the box (0 inside)."""
        p = np.asarray(p, float)
        return float(np.linalg.norm(np.maximum(self.lo - p, 0) + np.maximum(p - self.hi, 0)))

    def target_reason(self, p) -> str:
        if self.box_excess(p) > 0:
            return f"target {np.round(p, 3).tolist()} outside the workspace box {self.box_text}"
        return ""

    def joint_excess(self, q, margin: float) -> np.ndarray:
        """Per joint, how far (rad) ``q`` lies beyond its range shrunk by ``margin`` (0 within)."""
        q = np.asarray(q, float)
        return np.maximum(panda.Q_MIN + margin - q, 0) + np.maximum(q - (panda.Q_MAX - margin), 0)

    def path_reason(self, qs: np.ndarray, joint_space: bool) -> str:
        """Why the joint path ``qs`` (from the current commanded pose) may not run ("" if it may).
        A joint-space path is checked between its samples too (its EE path is curved)."""
        qs = np.asarray(qs, float)
        if joint_space:
            s = np.linspace(0.0, 1.0, 25)[:, None]
            qs = qs[0] + s * (qs[-1] - qs[0])
        start_box = self.box_excess(self.fk(qs[0])[0])
        start_joint = self.joint_excess(qs[0], self.path_joint_margin)
        for i, q in enumerate(qs):
            bad = np.flatnonzero(self.joint_excess(q, self.path_joint_margin) > start_joint + 1e-6)
            if bad.size:
                j = int(bad[0])
                return (f"joint {j + 1} would reach {q[j]:.3f} rad, within {self.path_joint_margin} rad of its "
                        f"limits {panda.Q_MIN[j]:.3f}..{panda.Q_MAX[j]:.3f}")
            p = self.fk(q)[0]
            if self.box_excess(p) > start_box + self.path_box_tolerance:
                return (f"the path leaves the workspace box {self.box_text} at {np.round(p, 3).tolist()} "
                        f"({i}/{len(qs) - 1} along it)")
        return ""

    def started(self, ee, q) -> None:
        """A motion starts here: the watch allows no more than this start's excess plus margins."""
        self._start = (self.box_excess(ee), self.joint_excess(q, self.watch_joint_margin))

    def watch_reason(self, ee, q) -> str:
        """Why the measured arm must be stopped now ("" while it is within its limits)."""
        box0, joint0 = self._start
        if self.box_excess(ee) > box0 + self.watch_box_margin:
            return f"left the workspace: EE at {np.round(ee, 3).tolist()} outside the box {self.box_text}"
        bad = np.flatnonzero(self.joint_excess(q, self.watch_joint_margin) > joint0 + 1e-3)
        if bad.size:
            j = int(bad[0])
            return (f"joint {j + 1} at {q[j]:.3f} rad, within {self.watch_joint_margin} rad of its limits "
                    f"{panda.Q_MIN[j]:.3f}..{panda.Q_MAX[j]:.3f}")
        return ""


class _OpTag(msgspec.Struct):
    type: str = ""


class _CommandPeek(msgspec.Struct):
    id: str = ""
    op: _OpTag = msgspec.field(default_factory=_OpTag)


_peek = msgspec.msgpack.Decoder(_CommandPeek)
PEEK_MAX_BYTES = 4096  # a real command is ~100 bytes; anything larger goes the normal (checked) way


def peek(payload: bytes) -> Optional[_CommandPeek]:
    """The id and operation tag of a RobotCommand payload, or None if they cannot be read."""
    if len(payload) > PEEK_MAX_BYTES:
        return None
    try:
        return _peek.decode(payload)
    except Exception:  # whatever is wrong with it, the dispatcher's decode says what
        return None
