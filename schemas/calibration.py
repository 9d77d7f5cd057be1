"""A personal calibration's prompts (``gesturebot calibrate swipes|static --live``) for whoever
watches it: the viewer draws them, the terminal prints the same ``text``."""
from __future__ import annotations

from typing import Literal, Optional

from .base import Finite, Message
from .domain import DYNAMIC_GESTURES, NO_GESTURE, STATIC_GESTURES

OTHER = "other"   # the label of a demonstrated motion that is not a swipe ("anything else")

CalibrationLabel = Literal[STATIC_GESTURES + DYNAMIC_GESTURES + (NO_GESTURE, OTHER)]
CalibrationPhase = Literal["show", "hold", "relax", "done", "failed"]


class CalibrationPrompt(Message, kw_only=True):
    """What the person being calibrated is to do now, sent at each change, stamped in frame time:
    a take starts (``show``: make ``label``'s motion or hand shape), the part of it that counts
    starts (``hold``: held hand shapes only), it ends (``relax``: until the next take, or while the
    profile is made after the last one), the profile is written (``done``: ``profile``, ``text`` the
    result) or the calibration stopped (``failed``: ``text`` says why). ``take`` counts from 1 of
    ``takes`` (relax: the take just ended); ``label_take`` of ``label_takes`` counts the takes of
    ``label``; ``seconds`` is how long the phase lasts (0: until the next prompt)."""

    calibrating: Literal["swipes", "static"]
    phase: CalibrationPhase
    text: str
    label: Optional[CalibrationLabel] = None
    say: str = ""
    take: int = 0
    takes: int = 0
    label_take: int = 0
    label_takes: int = 0
    seconds: Finite = 0.0
    profile: str = ""
