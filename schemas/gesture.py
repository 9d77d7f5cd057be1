"""Gesture recognition outputs: static pose probabilities and dynamic (swipe) detections."""
from __future__ import annotations

from typing import Literal

from .base import Finite, Message, Record
from .domain import DYNAMIC_GESTURES, NO_GESTURE, STATIC_GESTURES, DynamicLabel, StaticLabel

__all__ = ["DYNAMIC_GESTURES", "NO_GESTURE", "STATIC_GESTURES", "DynamicGesture", "HandGesture", "StaticGesture"]


class HandGesture(Record):
    """Calibrated class probabilities for one hand (they sum to 1, ``none`` included)."""

    side: Literal["left", "right"]
    label: StaticLabel
    confidence: Finite
    probabilities: dict[StaticLabel, Finite]


class StaticGesture(Message, kw_only=True):
    """Per-frame static classification of every hand in hand frame ``frame_seq``."""

    frame_seq: int
    hands: list[HandGesture] = []


class DynamicGesture(Message, kw_only=True):
    """A swipe decision over the palm-trajectory window [window_start, stamp] (s).

    ``label`` is a swipe class or ``none``; ``scores`` are calibrated per class; ``distance`` is the
    normalised DTW distance to the best template."""

    side: Literal["left", "right"]
    label: DynamicLabel
    confidence: Finite
    scores: dict[DynamicLabel, Finite]
    window_start: Finite
    distance: Finite = 0.0
