"""Continuous motion from the learning data, by subject: each real subject's recordings joined back
to back with no rest between them (the hand moves from where one ended to where the next began,
as it does between a person's gestures). The chains are learned from like augmented copies, and
cross-validation scores every subject's chains with the fold trees that never saw the subject, by
the Sequences' rule (pipelines/evaluation/sequences.py: a swipe is hit by a detection of its
direction whose stroke starts from 1 s before the recording to its end, fired by 1.5 s after;
every other detection is a false activation). SFINGE3D's Sequences stay the untouched test of
real continuous motion.

A chain holds up to three recordings of one subject, at most one swipe (in the middle): other,
swipe, other while the subject has both left, then three others. Segmented recordings end in the
rest their recorder cut them at; a chain has no such rest between them, as a person who goes on
gesturing has not. The moves between the recordings (a median 10-15 cm in these sets) are what a
detector must not take for swipes: on SFINGE3D's Sequences, 14 of v4.1's 34 false activations
come between gestures.
"""
from __future__ import annotations

import numpy as np

from pipelines.evaluation.datasets import REAL_SETS
from pipelines.evaluation.dynamic import PAD_S, points
from pipelines.evaluation.sequences import tally
from schemas.gesture import DYNAMIC_GESTURES
from services.swipe_detector.strokes import Judge, StrokeParams

from .dynamic import Recording, Rows, firing_floor

CHAIN = "chain"     # the label of a chain holding no swipe
TRANSITION_MPS = (0.15, 0.4)    # the hand's average speed between two gestures (minimum jerk: peak 1.9x)
TRANSITION_MIN_S = 0.25


def transition(a: np.ndarray, b: np.ndarray, fps: float, speed: float) -> np.ndarray:
    """The hand moving from sample ``a`` to sample ``b`` (palm, or palm and tip) on a minimum-jerk
    path at ``speed`` m/s on average (the palm's), without a rest; the samples strictly between."""
    dist = float(np.linalg.norm(points(b[None])[0][0] - points(a[None])[0][0]))
    n = max(2, int(round(max(TRANSITION_MIN_S, dist / speed) * fps)))
    tau = np.arange(1, n) / n
    s = 10 * tau ** 3 - 15 * tau ** 4 + 6 * tau ** 5
    return a + (b - a) * s.reshape((-1,) + (1,) * a.ndim)


def join(parts: list[Recording], rng: np.random.Generator) -> Recording:
    """One chain (an augmented copy of its subject's recordings, never scored as one recording):
    each recording where it was recorded, the hand moving from one's last sample to the next one's
    first (``transition``, average speed drawn from TRANSITION_MPS), never resting between them;
    its span is its swipe's part."""
    fps = parts[0].fps
    pieces, truth, t = [], [], 0.0
    for r in parts:
        if r.fps != fps:
            raise ValueError(f"a chain joins recordings of one rate: {r.fps} != {fps}")
        pos = np.asarray(r.pos, float)
        if pieces:
            pieces.append(transition(pieces[-1][-1], pos[0], fps, rng.uniform(*TRANSITION_MPS)))
            t += len(pieces[-1]) / fps
        pieces.append(pos)
        truth.append((r.label, t, t + (len(pos) - 1) / fps))
        t += len(pos) / fps
    swipe = next(((g, a, b) for g, a, b in truth if g in DYNAMIC_GESTURES), None)
    return Recording(np.concatenate(pieces), fps, swipe[0] if swipe else CHAIN, parts[0].source, parts[0].subject,
                     span=swipe[1:] if swipe else None, augmented=True, parts=truth)


def subject_chains(recs: list[Recording], seed: int = 0) -> list[Recording]:
    """The chains of every real subject's original recordings (shuffled by ``seed``)."""
    rng = np.random.default_rng(seed)
    mine: dict[tuple[str, str], list[Recording]] = {}
    for r in recs:
        if r.source in REAL_SETS and not r.augmented:
            mine.setdefault((r.source, r.subject), []).append(r)
    chains = []
    for key in sorted(mine):
        swipes = [r for r in mine[key] if r.label in DYNAMIC_GESTURES]
        others = [r for r in mine[key] if r.label not in DYNAMIC_GESTURES]
        swipes = [swipes[i] for i in rng.permutation(len(swipes))]
        others = [others[i] for i in rng.permutation(len(others))]
        while swipes or others:
            if swipes:
                parts = [*others[-1:], swipes.pop(), *others[-2:-1]]
                del others[-2:]
            else:
                parts, others = others[-3:], others[:-3]
            chains.append(join(parts, rng))
    return chains


def detections(judge: Judge, rows: Rows, params: StrokeParams) -> list[tuple[str, float, float]]:
    """What the node fires on a chain with ``judge``: (label, decision time, stroke start) in the
    chain's clock, as the node decides (p over the stroke's floor, never the twin of the stroke
    fired last)."""
    if not rows.labels:
        return []
    p = judge.batch(rows.labels, rows.features)
    fired, out = (np.inf, -np.inf), []
    for label, q, f, (t0, t1), at in zip(rows.labels, p, firing_floor(rows.features, params), rows.spans, rows.judged_at):
        if q >= f and not (t0 < fired[1] and t1 > fired[0]):
            fired = (t0, t1)
            out.append((label, float(at) - PAD_S, float(t0) - PAD_S))
    return out


def _brief(r: dict) -> dict:
    return {k: v for k, v in r.items() if k != "per_sequence"}


def cross_validated_chains(recs: list[Recording], fold: np.ndarray, chains: list[Recording], rows: list[Rows],
                           fold_trees: list, params: StrokeParams) -> dict:
    """Per real source, and per subject: its chains (``rows``: their candidates) scored by the
    fold trees that never saw the subject (``fold``: of ``recs``, cross_validate's)."""
    judges = [Judge(t) for t in fold_trees]
    fold_of = {(r.source, r.subject): int(f) for r, f in zip(recs, fold)}
    outcomes = [(i, c.parts, detections(judges[fold_of[(c.source, c.subject)]], x, params), len(c.pos) / c.fps)
                for i, (c, x) in enumerate(zip(chains, rows))]
    out = {}
    for src in sorted({c.source for c in chains}):
        mine = [i for i, c in enumerate(chains) if c.source == src]
        subjects = {w: _brief(tally([outcomes[i] for i in mine if chains[i].subject == w]))
                    for w in sorted({chains[i].subject for i in mine})}
        out[src] = dict(all=_brief(tally([outcomes[i] for i in mine])), subjects=subjects, chains=len(mine))
    return out
