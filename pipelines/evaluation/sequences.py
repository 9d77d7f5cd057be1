"""Online swipe detection on unsegmented recordings (SFINGE3D ``Sequences``): every swipe the
detector fires while a whole recording streams through it, scored against the annotated gestures.

The rule (fixed before any result was seen; docs/gestures.md "Untouched test"):
* each sequence (palm = the wrist joint, m, Leap axes, 20 fps) is padded with 0.5 s of the hand
  held still before and 1 s after and streamed through the swipe_detector node (evaluation/dynamic.py replay),
  deciding every 0.1 s; every fired swipe is a detection (direction, decision time, stroke start);
* a detection of direction D **hits** an annotated swipe of direction D when its stroke starts
  within the annotated interval [start, end], or up to 1.0 s (SFINGE's 20-frame margin) before
  it, and it is fired no later than 1.5 s after the interval ends; each annotated swipe is hit
  once at most (the first such detection);
* **every other detection is a false activation**: a wrong direction, a second detection of one
  swipe, one during another gesture or between gestures;
* swipe recall per direction = hits / annotated swipes; balanced accuracy = the mean over
  swipe_left and swipe_right; false-activation rate = false activations / annotated non-swipe
  gestures (each such gesture is one "other real motion", as a segmented recording is), also
  given per minute of recording.
"""
from __future__ import annotations

import numpy as np

from schemas.gesture import DYNAMIC_GESTURES, NO_GESTURE

from .dynamic import replay, swipe_node

EARLY_S = 1.0      # a stroke may start this long before the annotated start (20 frames at 20 fps)
LATE_S = 1.5       # ... and be fired at most this long after the annotated end


def stream(model, pos: np.ndarray, fps: float) -> list[tuple[str, float, float]]:
    """Every swipe the node fires on one recording: (label, decision time, stroke start), times
    in the recording's own clock."""
    return [(g.label, g.stamp, g.window_start) for g in replay(swipe_node(model), pos, fps) if g.label != NO_GESTURE]


def score(detections: list[tuple[str, float, float]], truth: list[tuple[str, float, float]]):
    """(hit flags per annotated gesture, false-activation detections) for one sequence."""
    hit = [False] * len(truth)
    false = []
    for label, t, start in detections:
        for j, (g, a, b) in enumerate(truth):
            if not hit[j] and g == label and a - EARLY_S <= start <= b and t <= b + LATE_S:
                hit[j] = True
                break
        else:
            false.append((label, t, start))
    return hit, false


def evaluate_sequences(model, sequences, fps: float = 20.0) -> dict:
    """Totals over ``sequences`` = [(index, palm, [(label, start s, end s)])]; per-sequence
    outcomes under ``per_sequence``."""
    return tally([(idx, truth, stream(model, pos, fps), len(pos) / fps) for idx, pos, truth in sequences])


def tally(outcomes) -> dict:
    """The scores of streamed recordings, ``outcomes`` = [(index, truth, detections, seconds)]."""
    swipes = [c for c in DYNAMIC_GESTURES if any(g == c for _, tr, _, _ in outcomes for g, _, _ in tr)]
    n = {c: 0 for c in swipes}
    hits = {c: 0 for c in swipes}
    n_other, n_false, seconds, per = 0, 0, 0.0, []
    false_by_context: dict[str, int] = {}
    for idx, truth, det, duration in outcomes:
        hit, false = score(det, truth)
        for (g, a, b), h in zip(truth, hit):
            if g in n:
                n[g] += 1
                hits[g] += int(h)
            else:
                n_other += 1
        n_false += len(false)
        seconds += duration
        for label, t, start in false:    # what the false activation overlapped (for the report)
            inside = [g for g, a, b in truth if a - EARLY_S <= start <= b + 0.5]
            key = inside[0] if inside else "between gestures"
            false_by_context[key] = false_by_context.get(key, 0) + 1
        per.append(dict(sequence=idx, truth=truth, detections=det, hits=hit, false=false))
    recall = {c: hits[c] / n[c] for c in swipes if n[c]}
    return dict(balanced_accuracy=float(np.mean(list(recall.values()))) if recall else 0.0,
                per_class_recall=recall, n_swipes=n, n_other_gestures=n_other, false_activations=n_false,
                false_activation_rate=n_false / max(n_other, 1), false_per_minute=n_false / max(seconds / 60, 1e-9),
                minutes=seconds / 60, false_by_context=false_by_context, per_sequence=per)
