"""What limits the swipe detector on SHREC'17's depth camera: how it grows with the people it
learns from, and how far its own candidates and features go with people it has already seen.

``python -m pipelines.training.swipe_curve [--data DIR] [--cache PKL] [--sizes 0 4 8 12 16]
[--out out/swipe_curve.json] [--plot docs/img/swipe_curve.png]``

On the learning set of ``gesturebot train dynamic`` (its candidates, positives, source weights,
trees and leave-subjects-out folds; ``--cache`` is the same pickle):

- **learning curve**: per fold, trees learned with only k of the fold's SHREC'17 training
  subjects (drawn at random, seeded by k; every other source whole) score the fold's held
  SHREC'17 subjects, for every k of ``--sizes`` (16 = all of them: the cross-validated figure);
- **in-sample**: the shipped trees' recipe fitted on every recording scores SHREC'17's own
  recordings: how far the recipe fits people it has already seen (on the whole learning set it
  does not learn them by heart; on SHREC'17 alone it does, to the candidate ceiling);
- **candidates**: the share of each swipe class whose recording has a candidate of its direction
  at all (no judge can fire the rest).

Every figure is SHREC'17 segmented (original recordings): balanced accuracy over the four swipes,
false activations on the other motions and on drawn X, V, +, at every CURVE_THRESHOLDS pair,
and the best balanced accuracy with both false activation rates <= ``FA_TARGET``.
"""
from __future__ import annotations

import argparse
import json
import os
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import msgspec
import numpy as np

from schemas.gesture import DYNAMIC_GESTURES
from services.swipe_detector.strokes import Judge

from . import dynamic as D
from .swipe_plot import save

SOURCE = "SHREC17"
SIZES = (0, 4, 8, 12, 16)
CURVE_THRESHOLDS = tuple((p, max(p, 0.9)) for p in (0.5, 0.6, 0.7, 0.8, 0.85, 0.9)) + \
    ((0.9, 0.95), (0.95, 0.97), (0.97, 0.98), (0.98, 0.99))
FA_TARGET = 0.03
RATES = ("balanced_accuracy", "false_activation_rate_other", "false_activation_rate_drawn")
_LEARNING: tuple = ()     # (recs, rows) for the fitting processes (inherited when they fork)


def with_subjects(recs, fold: np.ndarray, f: int, k: int, rng: np.random.Generator) -> np.ndarray:
    """The recordings fold ``f``'s trees learn from when they may see only ``k`` of its training
    subjects of SOURCE (drawn by ``rng``); every other source's training recordings whole."""
    source = np.array([r.source for r in recs])
    subject = np.array([r.subject for r in recs])
    training = sorted(set(subject[(source == SOURCE) & (fold != f)]))
    if k > len(training):
        raise ValueError(f"{k} {SOURCE} subjects asked for, fold {f} trains on {len(training)}")
    chosen = rng.choice(training, size=k, replace=False)
    return (fold != f) & ((source != SOURCE) | np.isin(subject, chosen))


def _fit(keep: np.ndarray) -> msgspec.Struct:
    recs, rows = _LEARNING
    idx = np.flatnonzero(keep)
    weights = np.zeros(len(recs))
    weights[idx] = D.source_weights([recs[i] for i in idx], [rows[i] for i in idx])
    return D.fit_judge(rows, weights, keep, D.BOOST)


def fit_all(recs, rows, masks: list, workers: int = 2, progress: bool = True) -> list:
    """The shipped recipe's BoostedTrees fitted on each mask's recordings (their own source
    weights), ``workers`` processes at a time."""
    from tqdm import tqdm

    global _LEARNING
    _LEARNING = (recs, rows)
    if workers <= 1:
        return [_fit(m) for m in tqdm(masks, desc="trees", disable=not progress)]
    import multiprocessing

    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("fork")) as pool:
        return list(tqdm(pool.map(_fit, masks), total=len(masks), desc="trees", disable=not progress))


def scored(recs) -> list[int]:
    """SOURCE's original segmented recordings (chains are augmented copies): what every figure here scores."""
    return [i for i, r in enumerate(recs) if r.source == SOURCE and not r.augmented]


def sweep(recs, rows, index: list[int], judge_of) -> list[dict]:
    """SOURCE's scores at every CURVE_THRESHOLDS pair, each recording judged by ``judge_of(i)``."""
    probs = {i: judge_of(i).batch(rows[i].labels, rows[i].features) for i in index if rows[i].labels}
    by_pair = D.scores_at([recs[i] for i in index], [rows[i] for i in index],
                          {n: probs[i] for n, i in enumerate(index) if i in probs}, CURVE_THRESHOLDS, (SOURCE,))
    return [dict(thresholds=pair, **{k: round(s[SOURCE][k], 4) for k in RATES}) for pair, s in by_pair.items()]


def at_target(points: list[dict], fa: float = FA_TARGET) -> dict | None:
    """The point of the sweep with the best balanced accuracy whose false activations on other
    motions and on drawn shapes are both <= ``fa`` (None: no threshold gets there)."""
    ok = [q for q in points if q["false_activation_rate_other"] <= fa and q["false_activation_rate_drawn"] <= fa]
    return max(ok, key=lambda q: q["balanced_accuracy"]) if ok else None


def candidate_ceiling(recs, rows) -> dict:
    """Per swipe class of SOURCE: the share of its recordings with a candidate of its direction;
    and the balanced accuracy a judge that fires exactly those would reach."""
    share = {}
    for c in DYNAMIC_GESTURES:
        have = [bool(rows[i].positive.any()) for i in scored(recs) if recs[i].label == c]
        if have:
            share[c] = round(float(np.mean(have)), 4)
    return dict(recall=share, balanced_accuracy=round(float(np.mean(list(share.values()))), 4))


def measure(recs, rows, sizes=SIZES, workers: int = 2, progress: bool = True) -> dict:
    """The report: the learning curve over ``sizes``, the in-sample sweep and the candidate ceiling."""
    fold = D.fold_of(recs)
    index = scored(recs)
    rngs = {k: np.random.default_rng(k) for k in sizes}            # one draw per fold, in fold order
    masks = {k: [with_subjects(recs, fold, f, k, rngs[k]) for f in range(D.FOLDS)] for k in sizes}
    trees = fit_all(recs, rows, [m for k in sizes for m in masks[k]] + [np.ones(len(recs), bool)], workers, progress)
    report = dict(source=SOURCE, folds=D.FOLDS, fa_target=FA_TARGET, candidates=candidate_ceiling(recs, rows),
                  learning_curve={}, in_sample={})
    for n, k in enumerate(sizes):
        judges = [Judge(t) for t in trees[n * D.FOLDS:(n + 1) * D.FOLDS]]
        report["learning_curve"][str(k)] = sweep(recs, rows, index, lambda i: judges[fold[i]])
    judge = Judge(trees[-1])
    report["in_sample"]["every subject learned from"] = sweep(recs, rows, index, lambda i: judge)
    return report


def summary(report: dict) -> str:
    def line(name, points):
        best = at_target(points, report["fa_target"])
        shipped = next(q for q in points if q["thresholds"] == "0.7 / 0.9")
        fmt = lambda q: f"{q['balanced_accuracy']:.3f} / {q['false_activation_rate_other']:.3f} / {q['false_activation_rate_drawn']:.3f}"
        return (f"  {name:38s} at 0.7 / 0.9: {fmt(shipped)}   best with FA <= {report['fa_target']}: "
                + (f"{fmt(best)} ({best['thresholds']})" if best else "none"))
    out = [f"{report['source']} segmented, BA / FA other / FA drawn:"]
    out += [line(f"{k} subjects learned from, cross-validated", p) for k, p in report["learning_curve"].items()]
    out += [line(f"in-sample, {name}", p) for name, p in report["in_sample"].items()]
    c = report["candidates"]
    out.append("  candidates of the swipe's direction: " + ", ".join(f"{k} {v:.3f}" for k, v in c["recall"].items())
               + f" (a perfect judge: BA {c['balanced_accuracy']:.3f})")
    return "\n".join(out)


def plot(report: dict, out: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2), sharey=True)
    lines = [(f"{k} subjects (cross-validated)", p, "-") for k, p in report["learning_curve"].items()]
    lines += [(f"in-sample, {name}", p, "--") for name, p in report["in_sample"].items()]
    for ax, fa, title in zip(axes, ("false_activation_rate_other", "false_activation_rate_drawn"),
                             ("other motions", "drawn X, V, +")):
        for label, points, style in lines:
            ax.plot([q[fa] for q in points], [q["balanced_accuracy"] for q in points], "o" + style, ms=3, label=label)
        ax.axhline(report["candidates"]["balanced_accuracy"], color="grey", lw=1, ls=":")
        ax.add_patch(plt.Rectangle((0, 0.97), report["fa_target"], 0.03, color="green", alpha=0.25))
        ax.set(title=f"{report['source']} segmented: {title}", xlabel="false activations", xlim=(0, 0.25), ylim=(0.2, 1.0))
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("balanced accuracy (swipes found)")
    axes[0].legend(fontsize=7, loc="lower right")
    fig.suptitle("Swipe detector v5 by the SHREC'17 subjects learned from; green: the target; dotted: every candidate found", fontsize=9)
    return save(fig, out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=str(D.SHARED_DATA))
    ap.add_argument("--cache", help="the candidates pickle of 'gesturebot train dynamic --cache' (written when absent)")
    ap.add_argument("--sizes", type=int, nargs="+", default=list(SIZES))
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default="out/swipe_curve.json")
    ap.add_argument("--plot", default="out/swipe_curve.png")
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    if not (args.cache and Path(args.cache).is_file()) and not Path(args.data, "shrec17_train").is_dir():
        raise SystemExit(f"{args.data}: no shrec17_train/ (the SHREC'17 training subjects this measures)")
    recs, rows = D.cached_learning_set(args.data, args.cache, progress=not args.no_progress)
    report = measure(recs, rows, args.sizes, args.workers, not args.no_progress)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(report, indent=1, sort_keys=True))
    print(summary(report))
    print(f"wrote {out}, {plot(report, Path(args.plot))}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
