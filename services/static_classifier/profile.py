"""A personal static-gesture profile: one JSON document, versioned.

    {"format": "gesturebot.static_profile", "version": 1, "sensor": "leap", "layout": "native",
     "classes": [...], "prototypes": [[...features...], ...], "labels": [...], "strength": 0.95,
     "bandwidth": 12.0, "meta": {...}}

``gesturebot calibrate static`` writes it from k demonstrations of each static gesture (and a few
other hand shapes, ``none``) of one person. It leaves the shipped model's weights alone and mixes
its probabilities with the person's nearest-prototype vote: with d_c the distance from the frame
to the nearest demonstrated frame of class c, measured between the model's own calibrated logits
(where the model has already put what matters for telling the classes apart; the raw 74 features
spread a person's frames too widely to find their neighbours), over ``bandwidth``, the vote is softmax(-d_c^2) over the classes shown and its share alpha =
``strength`` * exp(-min_c d_c^2). A frame like one the person showed takes their label; a frame
unlike all of them keeps the model's judgement, so a class shown once (k = 1), or not at all,
cannot override the model far from what was shown. ``sensor`` is the HandFrame source
the demonstrations came from: the static_classifier applies the profile to frames of that source
only. A file of another format, version or layout, or with arrays that do not fit, is refused with
the reason and the path.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import msgspec
import numpy as np

from runtime.versioned import read_versioned, write_versioned

from . import features as F

FORMAT = "gesturebot.static_profile"
VERSION = 1
N_FEATURES = {"native": F.N_NATIVE, "leap57": F.N_LEAP57}
MAX_PROTOTYPES_PER_CLASS = 24     # frames kept per class (spread over its demonstrations): a bounded cost per frame
STRENGTH = 0.95                   # the vote's share at distance 0 (< 1: the model keeps a say)
BANDWIDTH = 12.0                  # calibrated-logit distance at which the share falls to 1/e of it (docs/gestures.md)


class ProfileError(ValueError):
    """A static profile that cannot be used (the message names the file and the reason)."""


class StaticProfile(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    format: str = FORMAT
    version: int = VERSION
    sensor: str
    layout: str
    classes: list[str]
    prototypes: list[list[float]]       # raw layout features (the logits are taken at load, from the model in use) of the person's demonstrated frames ...
    labels: list[int]                   # ... and their class (an index into classes)
    strength: float = STRENGTH
    bandwidth: float = BANDWIDTH
    meta: dict[str, Any] = {}


def fit_profile(X: np.ndarray, y: np.ndarray, classes: list[str], layout: str, sensor: str,
                strength: float = STRENGTH, bandwidth: float = BANDWIDTH, meta: dict | None = None) -> StaticProfile:
    """A profile from one person's demonstrated frames X (raw ``layout`` features) and labels y
    (indices into ``classes``); at most MAX_PROTOTYPES_PER_CLASS frames per class, evenly spread."""
    X, y = np.asarray(X, float), np.asarray(y, int)
    if not sensor:
        raise ProfileError("a static profile needs the sensor its demonstrations came from")
    if X.ndim != 2 or X.shape[1] != N_FEATURES.get(layout, -1) or len(X) != len(y) or not len(X):
        raise ProfileError(f"demonstrations: X {X.shape} and y {y.shape} are not N frames of {layout} features "
                           f"({N_FEATURES.get(layout)}) with one label each")
    if y.min() < 0 or y.max() >= len(classes):
        raise ProfileError(f"demonstrations: labels outside 0..{len(classes) - 1} ({', '.join(classes)})")
    keep = np.concatenate([idx[np.linspace(0, len(idx) - 1, min(len(idx), MAX_PROTOTYPES_PER_CLASS)).round().astype(int)]
                           for idx in (np.flatnonzero(y == c) for c in np.unique(y))])
    good = keep[np.isfinite(X[keep]).all(axis=1)]
    return StaticProfile(sensor=sensor, layout=layout, classes=list(classes), prototypes=X[good].tolist(),
                         labels=y[good].tolist(), strength=strength, bandwidth=bandwidth, meta=meta or {})


def save_profile(profile: StaticProfile, path: str | Path) -> Path:
    return write_versioned(profile, path)


def load_profile(path: str | Path) -> StaticProfile:
    profile = read_versioned(path, StaticProfile, FORMAT, VERSION, "static profile", "gesturebot calibrate static",
                             ProfileError)
    n = N_FEATURES.get(profile.layout)
    if n is None:
        raise ProfileError(f"static profile {path}: unknown layout {profile.layout!r} (known: {', '.join(N_FEATURES)})")
    if not profile.sensor:
        raise ProfileError(f"static profile {path}: no sensor (a profile applies to the frames of one sensor)")
    if not profile.prototypes or len(profile.prototypes) != len(profile.labels) \
            or any(len(p) != n for p in profile.prototypes):
        raise ProfileError(f"static profile {path}: prototypes and labels do not fit (need one label per "
                           f"prototype of {n} {profile.layout} features)")
    if min(profile.labels) < 0 or max(profile.labels) >= len(profile.classes):
        raise ProfileError(f"static profile {path}: a label is outside its {len(profile.classes)} classes")
    if not 0 <= profile.strength <= 1 or profile.bandwidth <= 0:
        raise ProfileError(f"static profile {path}: strength must be in [0, 1] and bandwidth > 0 "
                           f"(got {profile.strength}, {profile.bandwidth})")
    return profile


class PersonalTerm:
    """A profile bound to a model: ``blend(logits, probs)`` mixes the model's probabilities of
    frames with the person's nearest-prototype vote, found from the frames' calibrated logits."""

    def __init__(self, profile: StaticProfile, model) -> None:
        if profile.layout != model.layout:
            raise ProfileError(f"made for the {profile.layout} layout, it cannot adjust a {model.layout} model "
                               "(set the static_classifier's model to one of its layout)")
        missing = sorted(set(profile.classes) - set(model.classes))
        if missing:
            raise ProfileError(f"classes {', '.join(missing)} are not the model's")
        self.prototypes = model.logits(np.asarray(profile.prototypes, float)) / model.temperature
        self.columns = np.array([model.classes.index(profile.classes[i]) for i in profile.labels])
        self.shown = np.unique(self.columns)
        self.strength, self.bandwidth = profile.strength, profile.bandwidth

    def blend(self, logits: np.ndarray, probs: np.ndarray) -> np.ndarray:
        d2 = ((logits[:, None, :] - self.prototypes[None]) ** 2).sum(-1) / self.bandwidth ** 2   # (frames, prototypes)
        nearest = np.stack([d2[:, self.columns == c].min(axis=1) for c in self.shown], 1)   # (frames, shown classes)
        closest = nearest.min(axis=1, keepdims=True)
        vote = np.exp(closest - nearest)
        vote /= vote.sum(axis=1, keepdims=True)
        alpha = self.strength * np.exp(-closest)      # near what the person showed: their vote; far: the model
        out = probs * (1.0 - alpha)
        out[:, self.shown] += alpha * vote
        return out
