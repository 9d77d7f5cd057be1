"""Hand tracking: a Leap-style skeleton per hand, both hands per frame.

Frame: the sensor frame (Leap convention): x to the user's right, y up, z toward the user, metres,
origin at the sensor. ``HandFrame.sensor_pose`` places the sensor in the world frame so every
consumer (deixis, viewer) can move rays and joints into the world without shared calibration.
"""
from __future__ import annotations

from typing import Annotated, Literal, Optional

import msgspec

from .base import Finite, Message, Pose, Record, Vec3

FINGER_NAMES = ("thumb", "index", "middle", "ring", "pinky")
BONE_NAMES = ("metacarpal", "proximal", "intermediate", "distal")


class Bone(Record):
    """One finger bone from ``prev_joint`` (toward the wrist) to ``next_joint`` (toward the tip), m."""

    prev_joint: Vec3
    next_joint: Vec3
    width: Finite = 0.0


class Finger(Record):
    """Four bones, metacarpal..distal. The thumb's metacarpal has zero length, as on the Leap."""

    bones: Annotated[list[Bone], msgspec.Meta(min_length=4, max_length=4)]


class Hand(Record):
    """One tracked hand in the sensor frame (m). Directions are unit vectors.

    ``direction`` points from the palm centre toward the fingers; ``palm_normal`` points out of the
    palm (down for a flat hand held palm-down). ``grab_strength`` and ``pinch_strength`` are the
    tracker's own estimates in 0..1 when it has them.
    """

    side: Literal["left", "right"]
    palm_position: Vec3
    palm_normal: Vec3
    direction: Vec3
    wrist: Vec3
    fingers: Annotated[list[Finger], msgspec.Meta(min_length=5, max_length=5)]
    palm_velocity: Vec3 = (0.0, 0.0, 0.0)
    grab_strength: Optional[Finite] = None
    pinch_strength: Optional[Finite] = None
    confidence: Finite = 1.0


class HandFrame(Message, kw_only=True):
    """All hands seen by one sensor at one instant. ``stamp`` is the event time in the run's time
    base; ``device_stamp`` the sensor's own clock (s); ``seq`` increases by one per device frame, so
    gaps reveal dropped frames."""

    seq: int
    device_stamp: Finite = 0.0
    hands: list[Hand] = []
    sensor_pose: Pose = msgspec.field(default_factory=Pose)
    source: str = ""
