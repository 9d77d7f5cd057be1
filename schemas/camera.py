"""What a camera-based hand source saw: a (downscaled) image and the hands' image landmarks, for
the operator to check the tracking (the viewer's camera panel). Sent at a bounded rate, apart from
hand/frame, so consumers of hands never pay for pixels."""
from __future__ import annotations

from typing import Annotated, Literal

import msgspec

from .base import Finite, Message, Record

Point2 = tuple[Finite, Finite]


class ImageHand(Record):
    """One detected hand: its 21 landmarks (MediaPipe order: wrist, thumb CMC..tip, index MCP..tip,
    middle, ring, pinky) in pixels of the image carried by the message."""

    side: Literal["left", "right"]
    landmarks: Annotated[list[Point2], msgspec.Meta(min_length=21, max_length=21)]
    score: Finite = 1.0


class CameraImage(Message, kw_only=True):
    """One camera image. ``frame_seq`` is the seq of the hand/frame built from it; ``data`` is the
    encoded image (``encoding``: ``jpeg``), ``width`` x ``height`` pixels."""

    frame_seq: int
    width: Annotated[int, msgspec.Meta(ge=1, le=8192)]
    height: Annotated[int, msgspec.Meta(ge=1, le=8192)]
    encoding: Literal["jpeg"] = "jpeg"
    data: bytes = b""
    hands: list[ImageHand] = []
    source: str = ""
