"""A person's held hand shapes, taken from live hand frames (``gesturebot calibrate static --live``).

The same prompted takes as for swipes (demonstrations.DemoTakes: time from frame stamps only, one
sensor): k takes of each static gesture, then a few of "any other hand shape" (``none``). A take
keeps the first hand of every frame; only the second half of each take counts (the first is the
hand getting into the shape; a ``hold`` prompt says when the counted half starts).
"""
from __future__ import annotations

import numpy as np

from schemas.gesture import NO_GESTURE, STATIC_GESTURES
from services.static_classifier import features as F

from .demonstrations import DemoTakes

SAY = {"grab": "a FIST", "pinch": "PINCH (thumb and index tips touching, the other fingers out)",
       "point": "POINT with the index", "two": "TWO (index and middle out)", "three": "THREE (thumb, index, middle)",
       "four": "FOUR (index to pinky out, thumb folded)", "five": "FIVE (open hand)", "thumbsup": "THUMBS UP",
       NO_GESTURE: "any OTHER hand shape (none of the above)"}


def static_prompts(k: int, others: int) -> list[str]:
    """The labels to show, in order: k of each static gesture, then ``others`` other hand shapes."""
    if k < 1 or others < 0:
        raise ValueError(f"calibration: k must be >= 1 and others >= 0 (got k={k}, others={others})")
    return [c for c in STATIC_GESTURES for _ in range(k)] + [NO_GESTURE] * others


class StaticTakes(DemoTakes):
    calibrating = "static"
    held_from = 0.5          # the first half of a take is the hand getting into the shape

    def say(self, label: str) -> str:
        return f"show {SAY.get(label, label)} and hold it"

    def keep(self, hand):
        return hand

    def frames(self, model) -> tuple[np.ndarray, np.ndarray]:
        """(X, y): ``model``'s features of the held half of every take, labels as model class indices."""
        Xs, ys = [], []
        for take in self.takes:
            held = [h for t, h in zip(take.times, take.points) if t >= take.start + self.held_from * self.take_s]
            if held:
                Xs.append(model.features(*F.hand_arrays(held)))
                ys.append(np.full(len(held), model.classes.index(take.label)))
        if not Xs:
            raise ValueError("no take had a hand in it")
        return np.concatenate(Xs), np.concatenate(ys)
