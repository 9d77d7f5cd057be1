"""Evaluating the swipe detector: trajectories are streamed through the swipe_detector node itself.

A trajectory is (T, 3): the palm, or (T, 2, 3): the palm and the index fingertip (``POINTS``).
``replay`` turns a trajectory into HandFrames at its fps (padded with ``pad_s`` of the hand
held still at its first position before and ``pad_after_s`` at its last after: the hand is in view
before and after a gesture, and a decision that waits for the end of a stroke can be made) and
feeds them to the node's ``hand/frame`` handler, collecting its gesture/dynamic outputs. A
segmented recording's outcome is the first swipe the node fires, or ``none``. Swipe recall is per
swipe class; balanced accuracy is their mean over the swipe classes present; the false-activation
rate is the fraction of non-swipe recordings on which any swipe fired.
"""
from __future__ import annotations

import msgspec
import numpy as np

from schemas.gesture import DYNAMIC_GESTURES, NO_GESTURE, DynamicGesture
from schemas.hand import Bone, Finger, Hand, HandFrame
from services.swipe_detector.model import SwipeModel
from services.swipe_detector.node import SwipeDetector, SwipeDetectorConfig

_BONE = Bone(prev_joint=(0.0, 0.0, 0.0), next_joint=(0.0, 0.0, 0.01))
_HAND = Hand(side="right", palm_position=(0.0, 0.0, 0.0), palm_normal=(0.0, -1.0, 0.0), direction=(0.0, 0.0, -1.0),
             wrist=(0.0, 0.0, 0.05), fingers=[Finger(bones=[_BONE] * 4) for _ in range(5)])
POINTS = ("palm", "index tip")
PAD_S = 0.5  # the hand held still before a recording: the node's clock runs this far ahead of it
_INDEX = 1


def points(traj: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(palm, index tip) of a trajectory; a palm-only trajectory's tip moves with its palm."""
    traj = np.asarray(traj, float)
    if traj.ndim == 3 and traj.shape[1:] == (2, 3):
        return traj[:, 0], traj[:, 1]
    if traj.ndim == 2 and traj.shape[1] == 3:
        return traj, traj
    raise ValueError(f"a trajectory is (T, 3) palm or (T, 2, 3) palm and index tip, not {traj.shape}")


def _hand(palm, tip) -> Hand:
    fingers = list(_HAND.fingers)
    fingers[_INDEX] = Finger(bones=[_BONE] * 3 + [Bone(prev_joint=tuple(map(float, palm)), next_joint=tuple(map(float, tip)))])
    return msgspec.structs.replace(_HAND, palm_position=tuple(map(float, palm)), fingers=fingers)


def swipe_node(model: SwipeModel | None = None, record_candidates: bool = False) -> SwipeDetector:
    """A fresh node (the shipped model unless ``model``)."""
    return SwipeDetector(SwipeDetectorConfig(record_candidates=record_candidates), model=model)


def replay(node: SwipeDetector, pos: np.ndarray, fps: float, pad_s: float = PAD_S,
           pad_after_s: float = 1.0) -> list[DynamicGesture]:
    """Every gesture/dynamic the node publishes while one trajectory (m, sensor axes; ``points``)
    streams through it; stamps and window starts in the recording's own clock (padding removed)."""
    pad = int(round(pad_s * fps))
    both = np.stack(points(pos), 1)
    path = np.concatenate([np.repeat(both[:1], pad, 0), both, np.repeat(both[-1:], int(round(pad_after_s * fps)), 0)])
    out = []
    for i, (p, q) in enumerate(path):
        for _, msg in node.handle("hand/frame", HandFrame(stamp=i / fps, seq=i, hands=[_hand(p, q)])):
            out.append(msgspec.structs.replace(msg, stamp=msg.stamp - pad_s, window_start=msg.window_start - pad_s))
    node.handle("hand/frame", HandFrame(stamp=len(path) / fps, seq=len(path)))     # the hand leaves
    return out


def first_swipe(node: SwipeDetector, pos: np.ndarray, fps: float) -> str:
    return next((g.label for g in replay(node, pos, fps) if g.label != NO_GESTURE), NO_GESTURE)


def scores(preds: list[str], labels: list[str]) -> dict:
    """Recall per swipe class, balanced accuracy over the swipe classes present (and with
    ``none`` as one more class: 1 - false activations), false activations on the other recordings
    (overall, on drawn shapes, on the rest, and by motion) and the swipe confusion."""
    from pipelines.evaluation.datasets import DRAWN_SHAPES

    swipes = [c for c in DYNAMIC_GESTURES if c in labels]
    recall = {c: float(np.mean([p == c for p, l in zip(preds, labels) if l == c])) for c in swipes}
    neg = [p != NO_GESTURE for p, l in zip(preds, labels) if l not in DYNAMIC_GESTURES]
    drawn = [p != NO_GESTURE for p, l in zip(preds, labels) if l in DRAWN_SHAPES]
    other = [p != NO_GESTURE for p, l in zip(preds, labels) if l not in DYNAMIC_GESTURES and l not in DRAWN_SHAPES]
    rate = lambda v: float(np.mean(v)) if v else 0.0
    per_motion: dict[str, list[bool]] = {}
    for p, l in zip(preds, labels):
        if l not in DYNAMIC_GESTURES:
            per_motion.setdefault(l, []).append(p != NO_GESTURE)
    cols = swipes + [NO_GESTURE]
    cm = np.zeros((len(swipes), len(cols)), int)
    for p, l in zip(preds, labels):
        if l in swipes:
            cm[swipes.index(l), cols.index(p) if p in cols else -1] += 1
    return dict(balanced_accuracy=float(np.mean(list(recall.values()))) if recall else 0.0,
                balanced_accuracy_with_none=float(np.mean(list(recall.values()) + ([1 - rate(neg)] if neg else [])))
                if recall or neg else 0.0,
                per_class_recall=recall, false_activation_rate=rate(neg),
                false_activation_rate_drawn=rate(drawn), false_activation_rate_other=rate(other), n_drawn=len(drawn),
                n_swipes=int(sum(l in swipes for l in labels)), n_negatives=len(neg),
                false_activations_by_motion={k: float(np.mean(v)) for k, v in per_motion.items()},
                confusion=dict(rows=swipes, cols=cols, counts=cm.tolist()))


def evaluate(model: SwipeModel | None, trajs: list[np.ndarray], labels: list[str], fps: float) -> dict:
    """The node's first swipe on each recording, scored (``model`` None: the shipped one)."""
    node = swipe_node(model)
    return scores([first_swipe(node, p, fps) for p in trajs], labels)
