"""Gesture recognition outputs: static pose probabilities and dynamic (swipe) detections."""
from __future__ import annotations

from typing import Literal

from .base import Finite, Message, Record

STATIC_GESTURES = ("grab", "pinch", "point", "two", "three", "four", "five", "thumbsup")
DYNAMIC_GESTURES = ("swipe_up", "swipe_down", "swipe_left", "swipe_right")
NO_GESTURE = "none"


class HandGesture(Record):
    """Calibrated class probabilities for one hand (they sum to 1, ``none`` included)."""

    side: Literal["left", "right"]
    label: str
    confidence: Finite
    probabilities: dict[str, Finite]


class StaticGesture(Message, kw_only=True):
    """Per-frame static classification of every hand in hand frame ``frame_seq``."""

    frame_seq: int
    hands: list[HandGesture] = []


class DynamicGesture(Message, kw_only=True):
    """A swipe decision over the palm-trajectory window [window_start, stamp] (s).

    ``label`` is a swipe class or ``none``; ``scores`` are calibrated per class; ``distance`` is the
    normalised DTW distance to the best template."""

    side: Literal["left", "right"]
    label: str
    confidence: Finite
    scores: dict[str, Finite]
    window_start: Finite
    distance: Finite = 0.0
