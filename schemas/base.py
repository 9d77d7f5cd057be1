"""Common vocabulary: the message base, geometry, and the rules for evolving messages.

Evolution rules (checked by tests/test_schemas.py):
  * every message carries ``v`` (its schema version) and ``stamp`` (event time, seconds, in the
    run's single time base: wall clock with real devices, sim time in simulation);
  * a new field is added only with a default, and ``v`` is bumped; a field is never renamed,
    retyped or reused; a tagged-union tag is never reused;
  * a new reader fills defaults for an older writer's message; an old reader *refuses* a newer
    writer's message, naming its version (``v`` above the reader's own, or below 1, is rejected, and
    so is any field the reader does not know). A robot must not act on a message whose meaning it
    only partly understands, and a strict schema bounds what a payload may hold (nesting depth and
    shape) before any of it reaches a node. Upgrade readers before writers.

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


class Record(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    """Base of every struct on the wire: keyword fields, unknown fields refused."""


class Message(Record):
    """Base of every bus message: schema version (``v``: its default is the version this code
    writes and the newest it reads) and event time (seconds)."""

    v: int = 1
    stamp: Finite = 0.0


class Pose(Record, frozen=True):
    """A rigid pose: position (m) and orientation quaternion (x, y, z, w) in the named frame."""

    position: Vec3 = ZERO3
    orientation: Quat = IDENTITY_QUAT
