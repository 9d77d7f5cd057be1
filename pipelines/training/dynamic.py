"""Learning the swipe detector (services/swipe_detector: strokes.py, model.py) and measuring it by
subject.

Every recording is streamed through the swipe_detector node (pipelines/evaluation/dynamic.py
replay) with an unfitted model: the strokes it judges (past the gates) are the candidates, with
their CONTEXT_FEATURES. The features depend on the stroke parameters only, never on the judge, so
the candidates are extracted once and every fit (cross-validation folds, the shipped model, a
personal calibration) reuses them. A candidate is positive when it is the swipe of a swipe
recording (its direction; for generated swipes inside the swipe's own span, for the simulated
operator inside the span of its swipe stroke); every other candidate (wind-ups, returns,
strokes of drawn shapes, shakes, grabs ...) is negative.

Data (docs/gestures.md "Protocol"): generated demonstrations (people/motion.py) and
the simulated operator's sentences, plus the real recordings learned from: SHREC'17's 20 training
subjects, GestureMidAir's 14 users, SFINGE3D Dictionary instances 1-18. Real recordings are
augmented (``augment``: mirrored, resized to 0.1-0.4 m, replayed at 0.3-1.8 m/s peak speed, tilted,
with depth-camera-like jitter). The outcome of a recording is the first candidate that fires, as
in the node; cross-validation leaves whole subjects out (``FOLDS`` folds over every source) and
scores only the held subjects' original recordings.
"""
from __future__ import annotations

import copy
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import numpy as np

from pipelines.evaluation.dynamic import points
from schemas.gesture import DYNAMIC_GESTURES, NO_GESTURE
from services.swipe_detector.model import SwipeModel
from services.swipe_detector.strokes import CONTEXT_FEATURES, Judge, StrokeParams, Template
from services.swipe_detector.trees import BoostedTrees

from .boosting import BoostParams, fit_trees

SHARED_DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data"
FOLDS = 5
PARAMS = StrokeParams()     # the shipped gates and thresholds (p_fire 0.7, p_fire_tip 0.9: >= the fuser's confidence floor 0.5)
BOOST = BoostParams()       # the shipped trees (cross-validated by subject, docs/gestures.md round 6)
# Personal calibration (chosen by nested leave-one-subject-out cross-validation on SHREC'17,
# docs/gestures.md): the person's strokes as templates, weight 8.
TEMPLATE_WEIGHT = 8.0


@dataclass
class Recording:
    """One segmented recording: path (m, sensor axes; (T, 3) palm or (T, 2, 3) palm and index tip,
    pipelines/evaluation/dynamic.py ``points``), fps, label, the swipe's span (s) if
    known, where it comes from, whose it is,
    its trial number, and whether it is an augmented copy (never scored as one recording); a chain
    of recordings (chains.py) has the (label, start s, end s) of each of its ``parts``."""
    pos: np.ndarray
    fps: float
    label: str
    source: str
    subject: str
    span: object = None
    trial: int = 0
    augmented: bool = False
    parts: Optional[list] = None


@dataclass
class Rows:
    """The candidates of one recording, in the order the node judged them."""
    features: np.ndarray                       # (n, len(CONTEXT_FEATURES))
    labels: list[str] = field(default_factory=list)
    positive: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    spans: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))   # (t0, t1) of each stroke, the node's clock
    judged_at: np.ndarray = field(default_factory=lambda: np.zeros(0))   # the decision that judged it, the node's clock


# ----------------------------------------------------------------------------- recordings

def generated_recordings(seed: int, n_users: int, reps: int, fps: float = 60.0) -> list[Recording]:
    """Generated demonstrations per simulated user: every swipe in every variant, every other
    motion and drawn shape."""
    from people.motion import DRAWN_MOTIONS, NEGATIVE_MOTIONS, SWIPE_VARIANTS, Style, demo_trajectory

    rng = np.random.default_rng(seed)
    out = []
    for u in range(n_users):
        style, who = Style.sample(rng), f"gen{seed}-{u}"
        for kind in DYNAMIC_GESTURES:
            for v in SWIPE_VARIANTS:
                for _ in range(reps):
                    _, pos, s0, s1 = demo_trajectory(kind, rng, style, fps=fps, variant=v)
                    out.append(Recording(pos, fps, kind, "generated", who, span=(s0, s1)))
        for kind in list(NEGATIVE_MOTIONS) + list(DRAWN_MOTIONS):
            for _ in range(reps):
                out.append(Recording(demo_trajectory(kind, rng, style, fps=fps)[1], fps, kind, "generated", who))
    return out


INDEX_TIP = (1, 4)          # in a hand model skeleton J (finger, joint): the index fingertip
OPERATOR_SWIPES = ("swipe {d}", "five; swipe {d}", "grab; swipe {d}")
OPERATOR_OTHERS = ("grab", "five; three", "point 0.55,0,0; grab", "pinch 0.05; roll 90", "thumbsup", "stop",
                   "two; four", "tap", "shake", "circle", "wave", "push")


def operator_scripts() -> list[tuple[str, str]]:
    """(sentence, label) of the operator's swipes and other sentences."""
    swipes = [(s.format(d=d), f"swipe_{d}") for s in OPERATOR_SWIPES for d in ("left", "right", "up", "down")]
    return swipes + [(s, s.split()[0]) for s in OPERATOR_OTHERS]


def operator_recordings(seeds, fps: float = 120.0, scripts=None) -> list[Recording]:
    """The simulated operator's own sentences (people/operator.py; default
    operator_scripts), one episode each (it winds up half a stroke the other way before a swipe):
    its palm and index tip, and for a swipe the span of its swipe stroke (the operator's own)."""
    from people.operator import Operator
    from people.script import parse

    scripts = scripts or operator_scripts()
    out = []
    for seed in seeds:
        for i, (text, label) in enumerate(scripts):
            op, t, path, span = Operator(parse(text), seed=seed * 100 + i), 0.0, [], None
            while t < 12.0 and not op.done:
                k = op.state(t)
                if k is not None:
                    if op.cur.stroke is not None and span is None and label in DYNAMIC_GESTURES:
                        span = tuple(len(path) / fps + (s - t) for s in op.cur.stroke)     # the recording's clock
                    path.append((k.palm, op.pose(k).J[0][INDEX_TIP]))
                t += 1 / fps
            if len(path) > 10:
                out.append(Recording(np.array(path), fps, label, "operator", f"op{seed}", span=span))
    return out


def real_recordings(data) -> list[Recording]:
    """What is learned from: SHREC'17 training subjects, GestureMidAir, SFINGE3D instances 1-18."""
    from pipelines.evaluation import datasets as DS

    out = []
    tr, lab, who, trial = DS.shrec17_trajectories(data)
    out += [Recording(p, 30.0, lab_, "SHREC17", w, trial=k) for p, lab_, w, k in zip(tr, lab, who, trial)]
    for name in ("GestureMidAir", "SFINGE3D"):
        tr, lab, who, fps = DS.real_trajectories(data, name, "dev")
        out += [Recording(p, fps, lab_, name, str(w)) for p, lab_, w in zip(tr, lab, who)]
    return out


MIRROR = {"swipe_left": "swipe_right", "swipe_right": "swipe_left"}
SIZE_M = (0.1, 0.4)          # swipe extents to cover
PEAK_MPS = (0.3, 1.8)        # swipe peak speeds to cover


def _peak_speed(pos: np.ndarray, fps: float) -> float:
    """The fastest of the recording's points over 0.1 s (as the detector smooths)."""
    k = max(1, int(round(0.1 * fps)))
    return float(np.linalg.norm(pos[k:] - pos[:-k], axis=-1).max() * fps / k) if len(pos) > k else 0.0


def augment(rec: Recording, rng: np.random.Generator, n: int) -> list[Recording]:
    """``n`` variants of a real recording: mirrored left-right half of the time (label too),
    resized about its mean so that its extent is drawn from SIZE_M (log-uniform), replayed so that
    its peak speed is drawn from PEAK_MPS, turned up to 15 deg in the sensor's x-y plane, and with
    0-4 mm of jitter (a depth camera's skeleton is noisier than a Leap's)."""
    out = []
    palm = points(rec.pos)[0]
    extent = float(np.ptp(palm, axis=0).max())
    for _ in range(n):
        pos, label = rec.pos.copy(), rec.label
        if rng.random() < 0.5:
            pos, label = pos * np.array([-1.0, 1.0, 1.0]), MIRROR.get(label, label)
        scale = np.exp(rng.uniform(*np.log(SIZE_M))) / max(extent, 1e-3)
        centre = points(pos)[0].mean(0)                 # every point about the palm's mean: the hand keeps its shape
        pos = centre + (pos - centre) * np.clip(scale, 0.3, 4.0)
        peak = _peak_speed(pos, rec.fps)
        speed = np.clip(np.exp(rng.uniform(*np.log(PEAK_MPS))) / max(peak, 1e-3), 0.4, 2.5)
        ti = np.arange(0.0, len(pos) - 1, speed)
        flat = pos.reshape(len(pos), -1)
        pos = np.stack([np.interp(ti, np.arange(len(pos)), flat[:, j]) for j in range(flat.shape[1])], 1)
        pos = pos.reshape((len(ti),) + rec.pos.shape[1:])
        a = np.radians(rng.uniform(-15.0, 15.0))
        R = np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])
        pos = pos @ R.T + rng.normal(0.0, rng.uniform(0.0, 0.004), pos.shape)
        out.append(Recording(pos, rec.fps, label, rec.source, rec.subject, trial=rec.trial, augmented=True))
    return out


# ----------------------------------------------------------------------------- candidates

def extraction_model(params: StrokeParams | None = None) -> SwipeModel:
    """A model with the stroke parameters and no trees: the node judges every stroke past the
    gates (probability 0, so it never fires) and records it."""
    return SwipeModel(params=params or StrokeParams())


def candidate_rows(rec: Recording, params: StrokeParams | None = None) -> Rows:
    from pipelines.evaluation.dynamic import replay, swipe_node

    node = swipe_node(extraction_model(params), record_candidates=True)
    replay(node, rec.pos, rec.fps)
    cands = node.candidates
    feats = np.array([c.features for c in cands]).reshape(len(cands), len(CONTEXT_FEATURES))
    labels = [c.label for c in cands]
    span = rec.span
    positive = np.array([rec.label in DYNAMIC_GESTURES and c.label == rec.label
                         and (span is None or (c.t0 - 0.5 < span[1] and c.t1 > span[0])) for c in cands], bool)
    return Rows(feats, labels, positive, np.array([(c.t0, c.t1) for c in cands]).reshape(len(cands), 2),
                np.array([c.judged_at for c in cands]))


def extract(recs: list[Recording], progress: bool = False, desc: str = "candidates", workers: int = 2) -> list[Rows]:
    """Candidate rows of every recording (``workers`` processes: the machine has two cores)."""
    from concurrent.futures import ProcessPoolExecutor

    from tqdm import tqdm

    if workers <= 1 or len(recs) < 50:
        return [candidate_rows(r) for r in tqdm(recs, desc=desc, disable=not progress, leave=False)]
    with ProcessPoolExecutor(workers) as pool:
        return list(tqdm(pool.map(candidate_rows, recs, chunksize=16), total=len(recs), desc=desc,
                         disable=not progress, leave=False))


# ----------------------------------------------------------------------------- fitting

def source_weights(recs: list[Recording], rows: list[Rows]) -> np.ndarray:
    """A weight per recording: generated + operator candidates weigh 1 in total, and so does each
    real set (SHREC'17's many candidates do not drown GestureMidAir's few)."""
    key = ["generated" if r.source in ("generated", "operator") else r.source for r in recs]
    count: dict[str, int] = {}
    for k, x in zip(key, rows):
        count[k] = count.get(k, 0) + len(x.labels)
    return np.array([1.0 / max(count[k], 1) for k in key])


def stack(rows: list[Rows], weights: np.ndarray, keep: np.ndarray):
    sel = [i for i in np.flatnonzero(keep) if len(rows[i].labels)]
    X = np.concatenate([rows[i].features for i in sel])
    y = np.concatenate([rows[i].positive for i in sel]).astype(float)
    w = np.concatenate([np.full(len(rows[i].labels), weights[i]) for i in sel])
    return X, y, w


def fit_judge(rows, weights, keep, params: BoostParams = BOOST, progress=None) -> BoostedTrees:
    """The detector's trees fitted on the candidates of the recordings ``keep`` selects."""
    X, y, w = stack(rows, weights, keep)
    return fit_trees(X, y, w, params, progress)


_FROM_TIP = CONTEXT_FEATURES.index("from_tip")


def firing_floor(features: np.ndarray, params: StrokeParams) -> np.ndarray:
    """The probability each candidate fires from: p_fire, a tip stroke's p_fire_tip (as the node)."""
    return np.where(features[:, _FROM_TIP] > 0.5, params.p_fire_tip, params.p_fire)


def outcome(judge: Judge, rows: Rows, params: StrokeParams) -> str:
    """The node's verdict on a recording: the first candidate at p >= p_fire (a tip stroke's at
    p >= p_fire_tip), or none."""
    if not rows.labels:
        return NO_GESTURE
    return first_firing(rows, judge.batch(rows.labels, rows.features), params)


def first_firing(rows: Rows, p: np.ndarray, params: StrokeParams) -> str:
    """The verdict from the candidates' probabilities ``p``: the first at or above its firing
    floor, or none."""
    return next((lab for lab, q, f in zip(rows.labels, p, firing_floor(rows.features, params)) if q >= f), NO_GESTURE)


# ----------------------------------------------------------------------------- protocol

def fold_of(recs: list[Recording], folds: int = FOLDS) -> np.ndarray:
    """Leave-subjects-out folds: each source's subjects dealt round-robin over the folds."""
    subjects: dict[str, list[str]] = {}
    for r in recs:
        subjects.setdefault(r.source, [])
        if r.subject not in subjects[r.source]:
            subjects[r.source].append(r.subject)
    index = {(s, w): i % folds for s, ws in subjects.items() for i, w in enumerate(sorted(ws))}
    return np.array([index[(r.source, r.subject)] for r in recs])


def learning_set(data, seed: int = 0, n_users: int = 12, reps: int = 2, n_augment: int = 3, progress: bool = True):
    """(recordings, their candidate rows): generated and operator recordings, the real recordings
    learned from (when ``data`` holds them), ``n_augment`` augmented copies of each and each real
    subject's recordings joined into continuous motion (chains.py; scored as chains too)."""
    from .chains import subject_chains

    recs = generated_recordings(seed, n_users, reps) + operator_recordings(range(1000 + seed, 1000 + seed + n_users))
    if data is not None and Path(data).is_dir():
        rng = np.random.default_rng(seed)
        real = real_recordings(data)
        recs += real + [a for r in real for a in augment(r, rng, n_augment)] + subject_chains(real, seed)
    return recs, extract(recs, progress)


def cached_learning_set(data, cache: str | None, seed: int = 0, n_augment: int = 3, progress: bool = True):
    """learning_set, read from the pickle ``cache`` when it exists and written to it when not (only
    for re-fitting with the same data and stroke parameters)."""
    import pickle

    if cache and Path(cache).is_file():
        with open(cache, "rb") as f:
            return pickle.load(f)
    recs, rows = learning_set(data, seed, n_augment=n_augment, progress=progress)
    if cache:
        with open(cache, "wb") as f:
            pickle.dump((recs, rows), f)
    return recs, rows


def train(recs, rows, seed: int = 0, log=print, progress: bool = False) -> SwipeModel:
    """The shipped model: the trees fitted on every recording."""
    from tqdm import tqdm

    weights = source_weights(recs, rows)
    with tqdm(total=BOOST.trees, desc="trees", disable=not progress, leave=False) as bar:
        trees = fit_judge(rows, weights, np.ones(len(recs), bool), progress=lambda _: bar.update())
    sources = sorted({f"{r.source}: {len({q.subject for q in recs if q.source == r.source})} subjects" for r in recs})
    n_cand = sum(len(x.labels) for x in rows)
    n_pos = int(sum(x.positive.sum() for x in rows))
    log(f"boosted trees: {BOOST.trees} of depth {BOOST.depth} over {len(CONTEXT_FEATURES)} features on {n_cand} candidates ({n_pos} swipes) "
        f"from {len(recs)} recordings ({sum(r.augmented for r in recs)} augmented)")
    return SwipeModel(params=copy.copy(PARAMS), trees=trees,
                      meta=dict(seed=seed, sources=sources, candidates=n_cand, positives=n_pos, boosting=str(BOOST),
                                augmentation=f"{SIZE_M} m, {PEAK_MPS} m/s peak, mirror, +-15 deg, 0-4 mm jitter"))


def cross_validate(recs, rows, folds: int = FOLDS, progress: bool = True):
    """For every original (not augmented) recording: its fold and the outcome of the trees fitted
    without its subject's fold; the fold trees too (for personal calibration on unseen people)."""
    from tqdm import tqdm

    weights = source_weights(recs, rows)
    fold = fold_of(recs, folds)
    preds = [None] * len(recs)
    fold_trees = []
    for f in tqdm(range(folds), desc="folds", disable=not progress, leave=False):
        fold_trees.append(fit_judge(rows, weights, fold != f))
        judge = Judge(fold_trees[-1])
        for i in np.flatnonzero(fold == f):
            if not recs[i].augmented:
                preds[i] = outcome(judge, rows[i], PARAMS)
    return fold, preds, fold_trees


SOURCES = ("SHREC17", "GestureMidAir", "SFINGE3D", "generated", "operator")


def by_subject(recs, preds, sources=SOURCES) -> dict:
    """Scores per source and per subject of the recordings that have a prediction."""
    from pipelines.evaluation.dynamic import scores

    out = {}
    for src in sources:
        idx = [i for i, r in enumerate(recs) if r.source == src and preds[i] is not None]
        if not idx:
            continue
        subj = {}
        for w in sorted({recs[i].subject for i in idx}):
            sel = [i for i in idx if recs[i].subject == w]
            subj[w] = scores([preds[i] for i in sel], [recs[i].label for i in sel])
        out[src] = dict(all=scores([preds[i] for i in idx], [recs[i].label for i in idx]), subjects=subj)
    return out


THRESHOLDS = ((0.5, 0.5), (0.5, 0.9), (0.6, 0.9), (0.7, 0.9), (0.8, 0.9), (0.9, 0.9), (0.9, 0.95))


def threshold_sweep(recs, rows, fold, fold_trees, pairs=THRESHOLDS) -> dict:
    """Cross-validated scores of every source at other (palm, tip) firing thresholds, from the
    same fold trees: how false activations trade against balanced accuracy."""
    judges = [Judge(t) for t in fold_trees]
    probs = {i: judges[fold[i]].batch(x.labels, x.features) for i, (r, x) in enumerate(zip(recs, rows))
             if not r.augmented and x.labels}
    return scores_at(recs, rows, probs, pairs)


def scores_at(recs, rows, probs: dict, pairs, sources=SOURCES) -> dict:
    """Per (palm, tip) pair and source: the scores of the original recordings, each judged by its
    candidates' probabilities ``probs[i]`` (none when absent) with first_firing at that pair."""
    import msgspec

    out = {}
    for palm, tip in pairs:
        params = msgspec.structs.replace(PARAMS, p_fire=palm, p_fire_tip=tip)
        preds = [None if r.augmented else first_firing(rows[i], probs[i], params) if i in probs else NO_GESTURE
                 for i, r in enumerate(recs)]
        out[f"{palm} / {tip}"] = {src: v["all"] for src, v in by_subject(recs, preds, sources).items()}
    return out


# ----------------------------------------------------------------------------- personal calibration

def personalise(model: SwipeModel, demos: list[Recording], **kw) -> SwipeModel:
    """The model fitted to one person's demonstrations (personalise_rows, ``kw`` its options)."""
    return personalise_rows(model, [candidate_rows(r, model.params) for r in demos], len(demos), **kw)


def personalise_rows(model: SwipeModel, rows: list[Rows], n_recordings: int,
                     template_weight: float = TEMPLATE_WEIGHT) -> SwipeModel:
    """The model with one person's candidates as their templates (strokes.Judge: the swipe
    strokes of their swipes, and every other stroke)."""
    if not any(x.positive.any() for x in rows):
        raise ValueError("calibration: the demonstrations hold no swipe stroke the detector judges")
    templates = [Template(lab, bool(pos), np.round(f, 5).tolist()) for x in rows
                 for lab, pos, f in zip(x.labels, x.positive, x.features)]
    meta = dict(model.meta, personalised=dict(recordings=n_recordings, candidates=len(templates),
                                              positives=sum(t.swipe for t in templates)))
    return SwipeModel(params=copy.copy(model.params), trees=model.trees, meta=meta, templates=templates,
                      template_weight=template_weight)


def calibration_by_subject(recs, rows, fold, fold_trees, ks=(1, 2, 3), source: str = "SHREC17", **kw) -> dict:
    """For each subject of ``source`` and k: the fold trees that never saw the subject, personalised
    (``kw``: personalise_rows) on the subject's first k trials of each class, scoring the subject's
    other trials (``uncalibrated``: the fold trees alone on the same trials)."""
    from pipelines.evaluation.dynamic import scores
    from services.swipe_detector.node import judge_of

    out: dict = {}
    for k in ks:
        per, all_p, all_l, plain = {}, [], [], []
        for w in sorted({r.subject for r in recs if r.source == source}):
            mine = [i for i, r in enumerate(recs) if r.source == source and r.subject == w and not r.augmented]
            demo, rest = first_trials([recs[i] for i in mine], k)
            base = SwipeModel(params=copy.copy(PARAMS), trees=fold_trees[fold[mine[0]]])
            personal = judge_of(personalise_rows(base, [rows[mine[j]] for j in demo], len(demo), **kw))
            preds = [outcome(personal, rows[mine[j]], PARAMS) for j in rest]
            labels = [recs[mine[j]].label for j in rest]
            per[w] = scores(preds, labels)
            all_p += preds
            all_l += labels
            plain += [outcome(judge_of(base), rows[mine[j]], PARAMS) for j in rest]
        out[f"k={k}"] = dict(all=scores(all_p, all_l), subjects=per, uncalibrated=scores(plain, all_l))
    return out


def first_trials(recs: list[Recording], k: int) -> tuple[list[int], list[int]]:
    """(demonstrations: a person's first ``k`` trials of each class, the rest)."""
    order = sorted(range(len(recs)), key=lambda i: (recs[i].label, recs[i].trial))
    seen: dict[str, int] = {}
    demo, rest = [], []
    for i in order:
        n = seen.get(recs[i].label, 0)
        (demo if n < k else rest).append(i)
        seen[recs[i].label] = n + 1
    return demo, rest
