"""Would the detector's judge close the gap the ceiling probe found, if it read the raw window?

``python -m pipelines.evaluation.swipe_window_probe [--data ../shared/data] [--epochs 20] [--judges features,conv,movement] [--json]``

The ceiling probe (swipe_ceiling.py) reaches 0.96 on SHREC'17 from the palm and the index tip with
the gesture cut out for it; the shipped detector reaches 0.84. This probe keeps everything of the
detector but its judge: the same node, gates and candidates (every stroke past the gates of
SHREC'17's 1,960 recordings and of 3 augmented copies of each, ``augment``), the same positives,
class weights, folds (``fold_of``) and first-firing outcome (``outcome``). It fits, per fold,

- ``features``: the shipped judge (boosted trees over the 127 CONTEXT_FEATURES) on these candidates only;
- ``conv``: a 1D convolution over the candidate's raw window (palm and tip from 1 s before the
  stroke to 0.7 s after it, 32 points, from the palm at the stroke's start, and velocities: the
  ceiling probe's input) joined with the 127 features in its last layer;
- ``movement``: what the ceiling probe does, made online: the candidate's whole movement (from the
  rest before its stroke to the rest after it, ``movement_span``: the hand still for REST_S)
  resampled to 32 points, classified by the ceiling probe's net among the recording classes
  (14 on SHREC'17); the candidate fires when the class of its own direction gets p >= the
  threshold (one threshold: the movement is the same whichever point's stroke it is),

and scores the held subjects' original recordings by subject at the shipped thresholds and others.
SHREC'17 only (a fast offline look, not a detector round: GestureMidAir, SFINGE3D and generated
hands are not learned from here, so ``features`` is not the shipped model's figure).
"""
from __future__ import annotations

import argparse
import sys
import time
from concurrent.futures import ProcessPoolExecutor

import msgspec
import numpy as np
import torch

from pipelines.bench._report import emit, table
from pipelines.evaluation.dynamic import PAD_S, points
from pipelines.training import dynamic as D
from services.swipe_detector.strokes import AFTER_S, BEFORE_S, Judge

WINDOW = 32
REST_S = 0.3   # a movement ends where both points stay under the detector's v_rest this long
THRESHOLDS = ((0.5, 0.9), (0.7, 0.9), (0.8, 0.9), (0.9, 0.95))
MOVEMENT_THRESHOLDS = tuple((p, p) for p in (0.3, 0.4, 0.5, 0.7))   # one threshold, either point's stroke


def movement_span(rec: D.Recording, t0: float, t1: float) -> tuple[float, float]:
    """(start, end), the node's clock, of the movement holding the stroke t0..t1: back from its
    start and on from its end to where palm and tip rest (under the detector's v_rest) for REST_S."""
    palm, tip = points(rec.pos)
    k = max(1, int(round(0.1 * rec.fps)))
    speed = np.maximum(np.linalg.norm(palm[k:] - palm[:-k], axis=1), np.linalg.norm(tip[k:] - tip[:-k], axis=1)) * rec.fps / k
    still = np.concatenate([np.ones(k // 2, bool), speed < D.PARAMS.v_rest, np.ones(k - k // 2, bool)])
    need = max(1, int(round(REST_S * rec.fps)))
    run = np.convolve(still, np.ones(need), "same") >= need - 0.5       # centred in a run of rest
    a, b = (int(np.clip(round((t - PAD_S) * rec.fps), 0, len(palm) - 1)) for t in (t0, t1))
    while a > 0 and not run[a]:
        a -= 1
    while b < len(palm) - 1 and not run[b]:
        b += 1
    return a / rec.fps + PAD_S, b / rec.fps + PAD_S


def window(rec: D.Recording, t0: float, t1: float, before: float = BEFORE_S, after: float = AFTER_S) -> np.ndarray:
    """(12, WINDOW): palm and tip from ``before`` s before t0 to ``after`` s after t1 (the node's
    clock), from the palm at t0 (m), then their velocities (x 10)."""
    palm, tip = points(rec.pos)
    frame = (np.linspace(t0 - before, t1 + after, WINDOW) - PAD_S) * rec.fps
    at = lambda x, f: np.stack([np.interp(f, np.arange(len(x)), x[:, j]) for j in range(3)], 1)
    start = at(palm, np.array([(t0 - PAD_S) * rec.fps]))[0]
    pos = np.concatenate([at(palm, frame), at(tip, frame)], 1) - np.tile(start, 2)
    vel = np.diff(pos, axis=0, prepend=pos[:1]) * 10
    return np.concatenate([pos, vel], 1).T.astype(np.float32)


class ConvJudge(torch.nn.Module):
    def __init__(self, n_features: int) -> None:
        super().__init__()
        self.conv = torch.nn.Sequential(
            torch.nn.Conv1d(12, 32, 5, padding=2), torch.nn.ReLU(), torch.nn.Conv1d(32, 32, 5, padding=2),
            torch.nn.ReLU(), torch.nn.MaxPool1d(2), torch.nn.Conv1d(32, 64, 3, padding=1), torch.nn.ReLU(),
            torch.nn.AdaptiveMaxPool1d(1), torch.nn.Flatten())
        self.head = torch.nn.Sequential(torch.nn.Linear(64 + n_features, 32), torch.nn.Tanh(), torch.nn.Linear(32, 1))

    def forward(self, w: torch.Tensor, f: torch.Tensor) -> torch.Tensor:
        return self.head(torch.cat([self.conv(w), f], 1)).squeeze(1)


def fit_conv(W, X, y, w, epochs: int, seed: int = 0):
    """ConvJudge by Adam on the weighted logistic loss (each class half the weight, as the shipped trees)."""
    torch.set_num_threads(1)
    torch.manual_seed(seed)
    mu, sd = X.mean(0), X.std(0) + 1e-6
    scale = float(np.abs(W).max())
    wt = np.asarray(w, float).copy()
    for c in (0.0, 1.0):
        wt[y == c] *= 0.5 / wt[y == c].sum()
    Wt, Xt = torch.from_numpy(W / scale), torch.tensor((X - mu) / sd, dtype=torch.float32)
    yt, wt = torch.tensor(y, dtype=torch.float32), torch.tensor(wt * len(y), dtype=torch.float32)
    model = ConvJudge(X.shape[1])
    opt = torch.optim.Adam(model.parameters(), lr=2e-3, weight_decay=1e-4)
    gen = torch.Generator().manual_seed(seed)
    for _ in range(epochs):
        for batch in torch.randperm(len(yt), generator=gen).split(256):
            opt.zero_grad()
            loss = (torch.nn.functional.binary_cross_entropy_with_logits(model(Wt[batch], Xt[batch]), yt[batch],
                                                                         reduction="none") * wt[batch]).mean()
            loss.backward()
            opt.step()
    model.eval()

    def prob(Wq, Xq):
        with torch.no_grad():
            return torch.sigmoid(model(torch.from_numpy(Wq / scale), torch.tensor((Xq - mu) / sd, dtype=torch.float32))).numpy()
    return prob


class Fixed:
    """A judge whose probabilities are already computed (``outcome`` reads only ``batch``)."""

    def __init__(self, p: np.ndarray) -> None:
        self.p = p

    def batch(self, labels, X) -> np.ndarray:
        return self.p


def fit_movement(recs, rows, moves, keep, classes: list[str], epochs: int):
    """The ceiling probe's net on every distinct movement of the kept recordings, labelled with
    its recording's class; returns movement windows -> class probabilities."""
    from pipelines.evaluation import swipe_ceiling as C

    W, y = [], []
    for i in np.flatnonzero(keep):
        for m in {tuple(span): win for span, win in moves[i]}.values():   # a movement once, however many strokes
            W.append(m)
            y.append(classes.index(recs[i].label))
    W = np.asarray(W, np.float32)
    scale = float(np.abs(W).max())
    nets = [C.fit(W / scale, np.asarray(y), len(classes), seed, epochs) for seed in range(2)]

    def prob(Wq):
        with torch.no_grad():
            x = torch.from_numpy(np.asarray(Wq, np.float32) / scale)
            return np.mean([torch.softmax(n(x), 1).numpy() for n in nets], axis=0)
    return prob


def thresholds(judge: str) -> tuple:
    return MOVEMENT_THRESHOLDS if judge == "movement" else THRESHOLDS


def run_fold(job):
    recs, rows, wins, moves, weights, fold, f, epochs, judges = job
    keep = fold != f
    probs = {}
    if "features" in judges:
        shipped = Judge(D.fit_judge(rows, weights, keep))
        probs["features"] = lambda i: shipped.batch(rows[i].labels, rows[i].features)
    if "conv" in judges:
        X, y, w = D.stack(rows, weights, keep)
        W = np.concatenate([wins[i] for i in np.flatnonzero(keep) if len(rows[i].labels)])
        conv = fit_conv(W, X, y, w, epochs)
        probs["conv"] = lambda i: conv(wins[i], rows[i].features)
    if "movement" in judges:
        classes = sorted({r.label for r in recs})
        move = fit_movement(recs, rows, moves, keep, classes, epochs)
        probs["movement"] = lambda i: move(np.array([m for _, m in moves[i]]))[
            np.arange(len(rows[i].labels)), [classes.index(c) for c in rows[i].labels]]
    out = {}
    for i in np.flatnonzero(fold == f):
        if recs[i].augmented:
            continue
        r = rows[i]
        out[i] = {(name, pair): D.outcome(Fixed(p(i) if r.labels else np.zeros(0)), r,
                                          msgspec.structs.replace(D.PARAMS, p_fire=pair[0], p_fire_tip=pair[1]))
                  for name, p in probs.items() for pair in thresholds(name)}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m pipelines.evaluation.swipe_window_probe")
    ap.add_argument("--data", default="../shared/data")
    ap.add_argument("--epochs", type=int, default=20)
    ap.add_argument("--judges", default="features,conv,movement")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    judges = args.judges.split(",")
    t0 = time.perf_counter()
    real = [r for r in D.real_recordings(args.data) if r.source == "SHREC17"]
    rng = np.random.default_rng(0)
    recs = real + [a for r in real for a in D.augment(r, rng, 3)]
    rows = D.extract(recs, progress=True, desc="SHREC'17 candidates")
    wins = [np.array([window(r, a, b) for a, b in x.spans]).reshape(len(x.labels), 12, WINDOW) for r, x in zip(recs, rows)]
    spans = [[movement_span(r, a, b) for a, b in x.spans] for r, x in zip(recs, rows)]
    moves = [[(span, window(r, *span, before=0.0, after=0.0)) for span in sp] for r, sp in zip(recs, spans)]
    print(f"{sum(len(x.labels) for x in rows)} candidates from {len(recs)} recordings "
          f"({time.perf_counter() - t0:.0f} s)", file=sys.stderr, flush=True)
    weights = D.source_weights(recs, rows)
    fold = D.fold_of(recs)
    preds: dict = {}
    with ProcessPoolExecutor(2) as pool:
        jobs = [(recs, rows, wins, moves, weights, fold, f, args.epochs, judges) for f in range(D.FOLDS)]
        for k, part in enumerate(pool.map(run_fold, jobs)):
            preds.update(part)
            print(f"fold {k + 1}/{D.FOLDS} ({time.perf_counter() - t0:.0f} s)", file=sys.stderr, flush=True)
    result = {"data": "SHREC'17 training split, 20 subjects; 3 augmented copies per recording learned from",
              "epochs": args.epochs, "judges": {}}
    for name in judges:
        for pair in thresholds(name):
            p = [preds[i][(name, pair)] if i in preds else None for i in range(len(recs))]
            s = D.by_subject(recs, p, sources=("SHREC17",))["SHREC17"]
            subj = [v["balanced_accuracy"] for v in s["subjects"].values()]
            result["judges"][f"{name} {pair[0]} / {pair[1]}"] = dict(
                ba=round(s["all"]["balanced_accuracy"], 3), fa_other=round(s["all"]["false_activation_rate_other"], 3),
                fa_drawn=round(s["all"]["false_activation_rate_drawn"], 3),
                recall={k: round(v, 3) for k, v in s["all"]["per_class_recall"].items()},
                worst_subject_ba=round(min(subj), 3), subjects_ge_097=int(sum(b >= 0.97 for b in subj)))
    rows_out = [[k, v["ba"], v["fa_other"], v["fa_drawn"], v["worst_subject_ba"], v["subjects_ge_097"],
                 " ".join(f"{c[6:]} {x}" for c, x in v["recall"].items())] for k, v in result["judges"].items()]
    emit(result, args.json, table(["judge, palm / tip threshold", "BA", "FA other", "FA drawn", "worst subject", ">= 0.97",
                                   "recall"], rows_out, "SHREC'17, the node's candidates, leave-subjects-out by subject"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
