"""dtw_classifier: hand/frame -> gesture/dynamic, swipe decisions per visible hand.

Keeps the palm trajectory of each hand (by side); every ``1 / decide_hz`` s of frame time (10 Hz
by default) it decides on it with the swipe model in data/templates/swipes.npz: by default the
stroke detector (strokes.py: the dominant fast straight stroke, judged with its context once it
has ended), or a DTW template set (dtw.py, ``gesturebot train dynamic --dtw``). One DynamicGesture
per visible hand per decision with the scores; ``label`` is a swipe only on the decision that
fires it. A hand that leaves the field has its history dropped.
"""
from __future__ import annotations

from typing import Optional

import msgspec

from runtime.node import Node, on
from schemas.gesture import DynamicGesture
from schemas.hand import HandFrame

from .dtw import default_templates_path, load_swipe_model, make_detector


class DtwClassifierConfig(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    templates: Optional[str] = None     # path of a templates .npz; default: the shipped swipes
    decide_hz: float = 10.0
    confirm: int = 2                    # DTW templates only: agreeing decisions to fire
    refractory_s: float = 0.8           # DTW templates only (the stroke detector judges each stroke once)

    def __post_init__(self) -> None:
        if not 1.0 <= self.decide_hz <= 200.0:
            raise ValueError("decide_hz must be 1..200")


class DtwClassifier(Node):
    name = "dtw_classifier"
    publishes = ("gesture/dynamic",)

    def __init__(self, config: DtwClassifierConfig | None = None) -> None:
        self.config = config or DtwClassifierConfig()
        self.templates = load_swipe_model(self.config.templates or default_templates_path())
        self.detectors: dict = {}
        self.next_decision: dict[str, float] = {}

    def _detector(self, side: str):
        if side not in self.detectors:
            c = self.config
            self.detectors[side] = make_detector(self.templates, c.confirm, c.refractory_s)
        return self.detectors[side]

    @on("hand/frame")
    def on_frame(self, frame: HandFrame):
        seen = {h.side for h in frame.hands}
        for side in list(self.detectors):
            if side not in seen:                     # the hand left: its trajectory ends
                del self.detectors[side]
                self.next_decision.pop(side, None)
        out = []
        period = 1.0 / self.config.decide_hz
        for hand in frame.hands:
            det = self._detector(hand.side)
            if det.times and frame.stamp + period < det.times[-1]:
                det.reset()                          # time went backwards (a new run): start over
                self.next_decision.pop(hand.side, None)
            det.push(frame.stamp, hand.palm_position)
            due = self.next_decision.setdefault(hand.side, frame.stamp)
            if frame.stamp + 1e-9 >= due:
                self.next_decision[hand.side] = max(due + period, frame.stamp)
                label, scores, dist, start = det.decide(frame.stamp)
                conf = scores.get(label, 0.0)
                out.append(("gesture/dynamic", DynamicGesture(
                    stamp=frame.stamp, side=hand.side, label=label, confidence=float(conf), scores=scores,
                    window_start=float(start), distance=float(min(dist, 1e6)))))
        return out


NODE = DtwClassifier
CONFIG = DtwClassifierConfig
