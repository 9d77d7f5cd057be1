"""Evaluating the swipe detector on trajectory files (or lists of trajectories).

Each trajectory is streamed through the same SwipeDetector the dtw_classifier node runs, sample
by sample at the file's fps, deciding every 0.1 s. Segmented recordings start and end with the
motion, so each is padded with ``pad_s`` of the hand held still at its first and last position
(the hand is in view before and after a gesture; 1 s after, so a decision that waits for
the end of a stroke can be made). A trajectory's outcome is the first swipe the
detector fires, or ``none``. Swipe recall is per swipe class; balanced accuracy is their mean over
the swipe classes present; the false-activation rate is the fraction of non-swipe trajectories
on which any swipe fired.
"""
from __future__ import annotations

import numpy as np

from schemas.gesture import DYNAMIC_GESTURES, NO_GESTURE
from services.dtw_classifier.dtw import TemplateSet, make_detector


def detect(ts, pos: np.ndarray, fps: float, pad_s: float = 0.5, decide_hz: float = 10.0,
           pad_after_s: float = 1.0) -> str:
    det = make_detector(ts)
    pad = int(round(pad_s * fps))
    path = np.concatenate([np.repeat(pos[:1], pad, 0), pos, np.repeat(pos[-1:], int(round(pad_after_s * fps)), 0)])
    step = 1.0 / decide_hz
    next_decision = step
    for i, p in enumerate(path):
        t = i / fps
        det.push(t, p)
        if t + 1e-9 >= next_decision:
            next_decision += step
            fired, *_ = det.decide(t)
            if fired != NO_GESTURE:
                return fired
    return NO_GESTURE


def evaluate(ts, trajs: list[np.ndarray], labels: list[str], fps: float, **kw) -> dict:
    preds = [detect(ts, p, fps, **kw) for p in trajs]
    swipes = [c for c in DYNAMIC_GESTURES if c in labels]
    recall = {}
    for c in swipes:
        sel = [p for p, l in zip(preds, labels) if l == c]
        recall[c] = float(np.mean([p == c for p in sel]))
    neg = [p for p, l in zip(preds, labels) if l not in DYNAMIC_GESTURES]
    fa = float(np.mean([p != NO_GESTURE for p in neg])) if neg else 0.0
    per_motion = {}
    for p, l in zip(preds, labels):
        if l not in DYNAMIC_GESTURES:
            per_motion.setdefault(l, []).append(p != NO_GESTURE)
    cm_labels = swipes + [NO_GESTURE]
    cm = np.zeros((len(swipes), len(cm_labels)), int)
    for p, l in zip(preds, labels):
        if l in swipes:
            cm[swipes.index(l), cm_labels.index(p) if p in cm_labels else -1] += 1
    return dict(balanced_accuracy=float(np.mean(list(recall.values()))) if recall else 0.0,
                per_class_recall=recall, false_activation_rate=fa, n_swipes=int(sum(l in swipes for l in labels)),
                n_negatives=len(neg), false_activations_by_motion={k: float(np.mean(v)) for k, v in per_motion.items()},
                confusion=dict(rows=swipes, cols=cm_labels, counts=cm.tolist()))
