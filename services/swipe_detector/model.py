"""The swipe detector's model file: one JSON document, versioned.

    {"format": "gesturebot.swipe_detector", "version": 5, "features": [...CONTEXT_FEATURES],
     "params": {StrokeParams}, "trees": {BoostedTrees}, "meta": {...}}

A file of another format, of an unknown version (version 4 held a net, 5 holds boosted trees),
with other feature names (a model trained on a different feature layout) or without fitted trees
is refused with the reason and the path.

A personal profile (``gesturebot calibrate swipes``) is the same document with ``sensor`` set: the
HandFrame ``source`` its demonstrations came from; it applies to frames of that source only. Its
``templates`` are the strokes of the user's demonstrations, which move the trees' judgement with
``template_weight`` (strokes.Judge).
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, Optional

import msgspec

from runtime.versioned import read_versioned, write_versioned

from .strokes import CONTEXT_FEATURES, StrokeParams, Template
from .trees import BoostedTrees

FORMAT = "gesturebot.swipe_detector"
VERSION = 5              # 3: palm and index-tip tracks; 4: + stroke profile and resampled window; 5: boosted trees, not a net


class ModelError(ValueError):
    """A swipe model file that cannot be used (the message names the file and the reason)."""


class SwipeModel(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    format: str = FORMAT
    version: int = VERSION
    features: list[str] = msgspec.field(default_factory=lambda: list(CONTEXT_FEATURES))
    params: StrokeParams = msgspec.field(default_factory=StrokeParams)
    trees: Optional[BoostedTrees] = None
    meta: dict[str, Any] = {}
    sensor: str = ""                    # a personal profile: the frame source it was calibrated on
    templates: list[Template] = []      # a personal profile: the user's demonstrated strokes ...
    template_weight: float = 0.0        # ... and how far they move the trees' log-odds (strokes.Judge)


def default_model_path() -> Path:
    from runtime.service import data_dir

    return data_dir() / "models" / "swipe_detector.json"


def load_model(path: str | Path, what: str = "swipe model", writer: str = "gesturebot train dynamic") -> SwipeModel:
    """The model at ``path``; a refusal names ``what`` it is and ``writer``, the command that makes a new one."""
    model = read_versioned(path, SwipeModel, FORMAT, VERSION, what, writer, ModelError)
    if tuple(model.features) != CONTEXT_FEATURES:
        raise ModelError(f"{what} {path}: trained on other features ({len(model.features)}, this code computes "
                         f"{len(CONTEXT_FEATURES)}); make a new one with '{writer}'")
    if model.trees is None:
        raise ModelError(f"{what} {path}: no fitted trees")
    n = len(CONTEXT_FEATURES)
    why = model.trees.check(n)
    if why:
        raise ModelError(f"{what} {path}: {why}")
    if any(len(t.features) != n for t in model.templates) or model.template_weight < 0:
        raise ModelError(f"{what} {path}: a template does not have {n} features, or the template weight is negative")
    return model


def load_profile(path: str | Path) -> SwipeModel:
    """A personal profile: a model file calibrated on one sensor (``sensor`` set). A profile made for
    an older model version is refused with the command that makes a new one (calibrating again)."""
    model = load_model(path, "swipe profile", "gesturebot calibrate swipes")
    if not model.sensor:
        raise ModelError(f"swipe profile {path}: not a personal profile (no sensor; written by 'gesturebot calibrate swipes')")
    return model


def save_model(model: SwipeModel, path: str | Path) -> Path:
    return write_versioned(model, path)
