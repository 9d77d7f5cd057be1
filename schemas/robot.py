"""The robot command protocol, robot state and teleoperation input.

A driver (sim_robot, or a real arm driver) accepts one ``RobotCommand`` at a time; a new command
preempts the running one. Each command's life (accepted -> running -> succeeded / failed, or
rejected at once, or preempted) is reported in ``RobotState.command`` at the state rate, with its
id, so a client waits for the id it sent. Poses are in the world (robot base) frame, metres and
radians. The end effector is the point between the finger pads; its identity orientation points
the gripper straight down with the fingers closing along world y.
"""
from __future__ import annotations

from typing import Literal, Optional, Union

import msgspec

from .base import Finite, Message, Pose, Quat, Record, Vec3
from .domain import CommandState


class MoveTo(Record, tag="move_to", kw_only=True):
    """Cartesian move of the end effector to ``position`` with ``orientation`` (None keeps the
    current one) at up to ``speed`` m/s, along a straight line."""

    position: Vec3
    orientation: Optional[Quat] = None
    speed: Finite = 0.3


class MoveJoints(Record, tag="move_joints", kw_only=True):
    """Joint-space move to 7 joint angles (rad) at up to ``speed_scale`` of the velocity limits."""

    q: list[Finite]
    speed_scale: Finite = 0.5


class SetGripper(Record, tag="gripper", kw_only=True):
    """Move the fingers to an opening ``width`` (m, 0..0.08)."""

    width: Finite


class Grasp(Record, tag="grasp", kw_only=True):
    """Close on an object until both pads touch; fails with a reason if nothing is held."""

    object_id: Optional[str] = None
    force: Finite = 50.0


class Release(Record, tag="release", kw_only=True):
    """Open to ``width`` (m) and let go of whatever is held."""

    width: Finite = 0.08


class Tilt(Record, tag="tilt", kw_only=True):
    """Pour: rotate the held object about the horizontal axis ``axis`` (world) by ``angle`` rad,
    keeping the grasp point in place, at ``speed`` rad/s."""

    angle: Finite
    axis: Vec3 = (1.0, 0.0, 0.0)
    speed: Finite = 1.0


class RotateWrist(Record, tag="rotate_wrist", kw_only=True):
    """Rotate the last joint by ``angle`` rad (relative) or to ``angle`` (absolute)."""

    angle: Finite
    relative: bool = True


class Push(Record, tag="push", kw_only=True):
    """Move the closed gripper horizontally by ``distance`` m along ``direction`` (world, unit)."""

    direction: Vec3
    distance: Finite
    speed: Finite = 0.1


class Stop(Record, tag="stop", kw_only=True):
    """Halt all motion now and hold position."""


class Home(Record, tag="home", kw_only=True):
    """Return to the ready pose."""


Operation = Union[MoveTo, MoveJoints, SetGripper, Grasp, Release, Tilt, RotateWrist, Push, Stop, Home]


class RobotCommand(Message, kw_only=True):
    """One primitive for the driver; ``id`` unique per run, ``intent_id`` ties it to its intent."""

    id: str
    op: Operation
    intent_id: Optional[str] = None


class CommandStatus(Record):
    """Life of one command; ``progress`` 0..1; ``reason`` says why it failed or was rejected."""

    id: str
    state: CommandState
    progress: Finite = 0.0
    reason: str = ""


class RobotState(Message, kw_only=True):
    """The arm at ``stamp``: joints (rad, rad/s), end-effector pose, gripper opening (m), the
    object held (if the driver knows it), the mode, and the current or last command. ``seq``
    counts the driver's states from 1: states can overtake one another on the bus, so readers keep
    the newest by (stamp, seq) (runtime/ordering.py); 0: the driver does not count them. A stop
    guard's acknowledgement of a robot/stop (services/sim_robot/stop_guard.py) repeats the newest
    periodic state's seq, stamped just after every state the driver had built when it was pulled."""

    q: list[Finite]
    dq: list[Finite] = []
    ee_pose: Pose = msgspec.field(default_factory=Pose)
    gripper_width: Finite = 0.0
    holding: Optional[str] = None
    mode: Literal["idle", "busy", "teleop", "stopped"] = "idle"
    command: Optional[CommandStatus] = None
    faults: list[str] = []
    seq: int = 0


class RobotTeleop(Message, kw_only=True):
    """Direct teleoperation target: end-effector position (world, m), yaw of the 7th joint (rad),
    optional gripper width (m). ``active`` False hands control back to the command protocol."""

    seq: int
    active: bool = True
    ee_target: Vec3 = (0.5, 0.0, 0.3)
    yaw: Finite = 0.0
    gripper: Optional[Finite] = None


class StopRequest(Message, kw_only=True):
    """Halt the arm now (``robot/stop``), from any station the deployment authorises: the operator's
    stop key, the viewer, the executor. Not a command: it has no id that could be refused as reused,
    it waits in no queue, and it preempts whatever runs or is queued; every one is a stop."""

    station: str = ""  # who asked (the stop key, viewer, bt_executor...), for the log
    reason: str = ""

    @property
    def command_id(self) -> str:
        """The id the driver reports this stop under (``RobotState.command``)."""
        return f"stop:{self.station or 'unnamed station'}@{self.stamp:.3f}"
