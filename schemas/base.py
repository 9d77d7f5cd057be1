"""Common vocabulary: the message base, geometry, and the rules for evolving messages.

Evolution rules (checked by tests/test_schemas.py):
  * every message carries ``v`` (its schema version) and ``stamp`` (event time, seconds, in the
    run's single time base: wall clock with real devices, sim time in simulation);
  * a new field is added only with a default, and ``v`` is bumped; a field is never renamed,
    retyped or reused; a tagged-union tag is never reused;
  * readers ignore unknown fields (msgspec's default), so an old reader reads a newer writer's
    message, and a new reader fills defaults for an older writer's message.

Frames and units: world frame is the robot base frame, metres, x forward (away from the robot,
toward the operator side of the table), y left, z up. Quaternions are (x, y, z, w), unit norm.
"""
from __future__ import annotations

from typing import Annotated

import msgspec

# Every real number on the bus is finite and bounded (|x| <= 1e12: wall-clock epoch seconds fit):
# NaN and infinities are refused by the decoder
# itself (msgspec constraints), naming the offending field, at C speed.
Finite = Annotated[float, msgspec.Meta(ge=-1e12, le=1e12, description="finite real number")]
Vec3 = tuple[Finite, Finite, Finite]
Quat = tuple[Finite, Finite, Finite, Finite]  # x, y, z, w

IDENTITY_QUAT: Quat = (0.0, 0.0, 0.0, 1.0)
ZERO3: Vec3 = (0.0, 0.0, 0.0)


class Message(msgspec.Struct, kw_only=True):
    """Base of every bus message: schema version and event time (seconds)."""

    v: int = 1
    stamp: Finite = 0.0


class Pose(msgspec.Struct, kw_only=True, frozen=True):
    """A rigid pose: position (m) and orientation quaternion (x, y, z, w) in the named frame."""

    position: Vec3 = ZERO3
    orientation: Quat = IDENTITY_QUAT
