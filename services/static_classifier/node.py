"""static_classifier: hand/frame -> gesture/static, calibrated probabilities per hand, every frame.

The model (data/models/static_native.npz by default) reads hand-shape features that do not depend
on where the hand is or how it is turned (features.native); its classes are the static set plus
``none`` (an explicit no-gesture outcome trained on other hand shapes). ``min_confidence`` turns a
low-confidence winner into ``none`` as well. A frame without hands yields a message with no hands,
so consumers see that the hands left.

``profile`` (``gesturebot calibrate static``) adds one person's nearest-prototype term to the
logits (profile.py), for frames whose ``source`` is the profile's sensor only; frames from another
source use the shipped model, counted (``frames_other_sensor`` in ``gesturebot ps``) and logged
once per source.
"""
from __future__ import annotations

import logging
from typing import Optional

import msgspec
import numpy as np

from runtime.config import ConfigError
from runtime.node import Node, on
from schemas.gesture import NO_GESTURE, STATIC_GESTURES, HandGesture, StaticGesture
from schemas.hand import HandFrame

from . import features as F
from .model import StaticModel, default_model_path
from .profile import PersonalTerm, ProfileError, load_profile

log = logging.getLogger("gesturebot.static_classifier")


class StaticClassifierConfig(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    model: Optional[str] = None          # path of a model .npz; default: the shipped native model
    min_confidence: float = 0.5          # below this the label is "none"
    publish_empty: bool = True           # publish a message for frames without hands
    profile: Optional[str] = None        # a personal profile (gesturebot calibrate static), for frames of its sensor


class StaticClassifier(Node):
    name = "static_classifier"
    publishes = ("gesture/static",)

    def __init__(self, config: StaticClassifierConfig | None = None) -> None:
        self.config = config or StaticClassifierConfig()
        path = self.config.model or default_model_path("native")
        self.model = StaticModel.load(path)
        self.classes = self.model.classes
        catalogue = STATIC_GESTURES + (NO_GESTURE,)
        if set(self.classes) != set(catalogue):  # a model learnt for another set of gestures
            raise ConfigError(f"static model {path}: its classes do not match the domain catalogue's static gestures "
                              f"(missing: {', '.join(g for g in catalogue if g not in self.classes) or 'none'}; "
                              f"unknown: {', '.join(c for c in self.classes if c not in catalogue) or 'none'}); "
                              "retrain it: gesturebot train static")
        self.profile, self.personal = None, None
        if self.config.profile:
            try:
                self.profile = load_profile(self.config.profile)        # its errors name the file
                self.personal = PersonalTerm(self.profile, self.model)
            except ProfileError as exc:
                raise ConfigError(str(exc) if self.profile is None else f"static profile {self.config.profile}: {exc}") from exc
        self.frames_other_sensor: dict[str, int] = {}

    def _personal_for(self, source: str):
        """The profile's term for frames of its sensor; None (the shipped model) for any other
        source, counted and said once per source: a profile never silently applies elsewhere."""
        if self.profile is None or source == self.profile.sensor:
            return self.personal
        if source not in self.frames_other_sensor:
            log.warning("static_classifier: profile %s was calibrated on sensor %r; frames from %r use the shipped model",
                        self.config.profile, self.profile.sensor, source)
        self.frames_other_sensor[source] = self.frames_other_sensor.get(source, 0) + 1
        return None

    def service_status(self) -> dict:
        if self.profile is None:
            return {}
        return {"profile_sensor": self.profile.sensor, "frames_other_sensor": dict(self.frames_other_sensor)}

    def classify(self, hands, personal: PersonalTerm | None = None) -> list[HandGesture]:
        J, palm, wrist, d, n, sign = F.hand_arrays(hands)
        ok = np.isfinite(J).all(axis=(1, 2, 3))
        probs = np.zeros((len(hands), len(self.classes)))
        if ok.any():
            probs[ok] = self.model.predict_proba(
                self.model.features(J[ok], palm[ok], wrist[ok], d[ok], n[ok], sign[ok]), personal)
        probs[~ok, self.classes.index(NO_GESTURE)] = 1.0
        out = []
        for h, p in zip(hands, probs):
            k = int(p.argmax())
            label = self.classes[k] if p[k] >= self.config.min_confidence else NO_GESTURE
            out.append(HandGesture(side=h.side, label=label, confidence=float(p[k]),
                                   probabilities={c: float(v) for c, v in zip(self.classes, p)}))
        return out

    @on("hand/frame")
    def on_frame(self, frame: HandFrame):
        if not frame.hands and not self.config.publish_empty:
            return []
        hands = self.classify(frame.hands, self._personal_for(frame.source)) if frame.hands else []
        return [("gesture/static", StaticGesture(stamp=frame.stamp, frame_seq=frame.seq, hands=hands))]


NODE = StaticClassifier
CONFIG = StaticClassifierConfig
