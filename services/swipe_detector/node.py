"""swipe_detector: hand/frame -> gesture/dynamic, swipe decisions per visible hand.

Keeps the palm and index fingertip trajectories of each hand (by side); every ``1 / decide_hz`` s
of frame time (10 Hz by default; the left hand half a period after the right, so that a frame
carries at most one decision) its StrokeDetector (strokes.py) decides on it with the swipe model
(data/models/swipe_detector.json). A decision is split over two frames so that no frame pays for
both halves: the grid frame cuts the path into strokes, and when strokes are due the next frame
of that hand judges them (their context features and the trees) and carries the decision. One
DynamicGesture per visible hand per decision; ``label`` is a swipe only on the decision that fires
it. A hand that leaves the field has its queued strokes judged and its history dropped.
"""
from __future__ import annotations

import logging
from typing import Optional

import msgspec
import numpy as np

from runtime.node import Node, on
from schemas.gesture import DynamicGesture
from schemas.hand import FINGER_NAMES, HandFrame

from .model import SwipeModel, default_model_path, load_model, load_profile
from .strokes import Candidate, Judge, StrokeDetector, compile_kernels

log = logging.getLogger("gesturebot.swipe_detector")
INDEX = FINGER_NAMES.index("index")
PHASE = {"right": 0.0, "left": 0.5}     # of a decision period: two hands never decide on the same frame


def _grid_point(t: float, period: float, phase: float) -> float:
    """The first decision time at or after ``t`` on the grid (k + phase) x period."""
    return (np.ceil(t / period - phase - 1e-6) + phase) * period


class SwipeDetectorConfig(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    model: Optional[str] = None         # swipe model .json; default: the shipped one
    profile: Optional[str] = None       # a personal profile (gesturebot calibrate swipes), for frames of its sensor
    decide_hz: float = 10.0
    record_candidates: bool = False     # keep every judged stroke in ``candidates`` (training, diagnostics)

    def __post_init__(self) -> None:
        if not 1.0 <= self.decide_hz <= 200.0:
            raise ValueError("decide_hz must be 1..200")


def judge_of(model: SwipeModel) -> Judge:
    """The model's trees with its personal templates (none in the shipped model)."""
    return Judge(model.trees, model.templates, model.template_weight)


class SwipeDetector(Node):
    name = "swipe_detector"
    publishes = ("gesture/dynamic",)

    def __init__(self, config: SwipeDetectorConfig | None = None, model: SwipeModel | None = None) -> None:
        """``model``: an in-memory model (training, evaluation) instead of the file in the config."""
        self.config = config or SwipeDetectorConfig()
        self.model = model or load_model(self.config.model or default_model_path())
        self.judge = judge_of(self.model)
        compile_kernels()
        self.profile = load_profile(self.config.profile) if self.config.profile else None
        self.profile_judge = judge_of(self.profile) if self.profile else None
        self.refused_sources: set[str] = set()
        self.candidates: Optional[list[Candidate]] = [] if self.config.record_candidates else None
        self.detectors: dict[str, StrokeDetector] = {}
        self.next_decision: dict[str, float] = {}

    def _detector(self, side: str, source: str) -> StrokeDetector:
        if side not in self.detectors:
            self.detectors[side] = StrokeDetector(*self._model_for(source), self.candidates)
        return self.detectors[side]

    def _model_for(self, source: str):
        """The profile's parameters and judge for frames of its sensor, else the shipped model's
        (said once per other source: a profile never silently applies to another sensor)."""
        if self.profile is None:
            return self.model.params, self.judge
        if source == self.profile.sensor:
            return self.profile.params, self.profile_judge
        if source not in self.refused_sources:
            self.refused_sources.add(source)
            log.warning("swipe_detector: profile %s was calibrated on sensor %r; frames from %r use the shipped model",
                        self.config.profile, self.profile.sensor, source)
        return self.model.params, self.judge

    @on("hand/frame")
    def on_frame(self, frame: HandFrame):
        out = []
        seen = {h.side for h in frame.hands}
        for side in list(self.detectors):
            if side not in seen:                     # the hand left: its trajectory ends, judged as far as it went
                det = self.detectors.pop(side)
                if det.queued:
                    out.append(_message(frame.stamp, side, det.judge_queued()))
                self.next_decision.pop(side, None)
        period = 1.0 / self.config.decide_hz
        for hand in frame.hands:
            det = self._detector(hand.side, frame.source)
            if frame.stamp + period < det.history.last:
                det.reset()                          # time went backwards (a new run): start over
                self.next_decision.pop(hand.side, None)
            det.push(frame.stamp, hand.palm_position, hand.fingers[INDEX].bones[-1].next_joint)
            if det.queued:                           # the strokes the last decision queued, judged a frame later
                out.append(_message(frame.stamp, hand.side, det.judge_queued()))
            due = self.next_decision.setdefault(hand.side, frame.stamp)     # a new hand: decide now, then on its grid
            if frame.stamp + 1e-9 >= due:
                self.next_decision[hand.side] = _grid_point(max(due + period, frame.stamp), period, PHASE[hand.side])
                if not det.queue(frame.stamp):
                    out.append(_message(frame.stamp, hand.side, det.none(frame.stamp)))
        return out


def _message(stamp: float, side: str, d) -> tuple:
    return ("gesture/dynamic", DynamicGesture(
        stamp=stamp, side=side, label=d.label, confidence=float(d.scores.get(d.label, 0.0)), scores=d.scores,
        window_start=float(d.window_start), distance=float(min(d.distance, 1e6))))


NODE = SwipeDetector
CONFIG = SwipeDetectorConfig
