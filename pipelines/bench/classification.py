"""``gesturebot bench classification``: gesture accuracy on real hands, ours beside the research
system's simpler baselines, on data no model here was trained on.

Data (../shared/data; cite when reporting): static = SFINGE3D held-pose frames (Caputo, Giachetti
et al., "SFINGE 3D", Computers & Graphics 2020), class mapping in pipelines/evaluation/datasets.py;
dynamic = SHREC'17 training subjects (De Smedt et al. 2017; depth camera), GestureMidAir (Caputo,
Giachetti et al.; 14 users, index-fingertip trajectories) and SFINGE3D swipes, and online
detection on SFINGE3D's unsegmented Sequences (pipelines/evaluation/sequences.py). The static
models are trained on generated hands only; the swipe detector's net learned from generated hands,
SHREC'17, GestureMidAir and SFINGE3D instances 1-18, so its figures here on those are on its own
training data (the figures on unseen people are the leave-subjects-out ones of ``gesturebot train
dynamic --cv``, docs/gestures.md); SFINGE3D instances 19-36 and the Sequences were never learned
from. Recall is per class, averaged (balanced accuracy).

Baselines, as in the research system: static = hand-tuned finger thresholds (a finger is extended
when its tip is far from the palm, the pinch is a thumb-index gap), dynamic = a plain Euclidean
matcher (1 s window, 20 points, normalised for position and size, nearest straight-stroke template,
fixed rejection distance) instead of the stroke detector.
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from pipelines.bench._report import emit, table
from schemas.domain import domain
from schemas.gesture import DYNAMIC_GESTURES, NO_GESTURE, STATIC_GESTURES

SHARED = Path(__file__).resolve().parents[2].parent / "shared" / "data"
PAPER = {"static": {"ours": 0.991, "baseline": 0.843}, "dynamic": {"ours": 0.873, "baseline": 0.72}}
# leap57 [42:57]: fingertip/palm distances (mm) in combinations order of thumb..pinky, palm
TIP_PALM = {"thumb": 4, "index": 8, "middle": 11, "ring": 13, "pinky": 14}
THUMB_INDEX = 0
EXTENDED_MM = {"thumb": 70.0, "index": 70.0, "middle": 72.0, "ring": 68.0, "pinky": 58.0}
SHAPES = {  # which fingers are extended (thumb, index, middle, ring, pinky)
    "grab": (0, 0, 0, 0, 0), "point": (0, 1, 0, 0, 0), "two": (0, 1, 1, 0, 0), "three": (1, 1, 1, 0, 0),
    "four": (0, 1, 1, 1, 1), "five": (1, 1, 1, 1, 1), "thumbsup": (1, 0, 0, 0, 0),
}


def threshold_classifier(X: np.ndarray) -> np.ndarray:
    """Hand-tuned rules on leap57 distances; index into STATIC_GESTURES + (none,)."""
    d = X[:, 42:57]
    ext = np.stack([d[:, TIP_PALM[f]] > EXTENDED_MM[f] for f in TIP_PALM], axis=1).astype(int)
    classes = list(STATIC_GESTURES) + [NO_GESTURE]
    pred = np.full(len(X), classes.index(NO_GESTURE))
    for name, pattern in SHAPES.items():
        pred[(ext == np.array(pattern)).all(1)] = classes.index(name)
    pinch = (d[:, THUMB_INDEX] < 30.0) & ext[:, 2:].all(1)
    pred[pinch] = classes.index("pinch")
    return pred


def euclidean_detector(traj: np.ndarray, fps: float, window_s: float = 1.0, reject: float = 0.22,
                       min_extent: float = 0.08) -> str:
    """First swipe whose normalised 1 s window of the palm path is within ``reject`` (RMS) of a
    straight stroke."""
    from pipelines.evaluation.dynamic import points
    from services.swipe_detector.strokes import ideal_template

    traj = points(traj)[0]
    templates = {k: ideal_template(v) for k, v in domain().swipe_directions.items()}
    n = max(2, int(window_s * fps))
    pad = np.concatenate([np.repeat(traj[:1], n // 2, 0), traj, np.repeat(traj[-1:], n, 0)])
    for end in range(n, len(pad), max(1, int(fps / 10))):
        w = pad[end - n:end]
        w = w[np.linspace(0, len(w) - 1, 20).astype(int)]
        extent = float(np.max(np.ptp(w, axis=0)))
        if extent < min_extent:
            continue
        w = (w - w.mean(0)) / extent
        dist = {k: float(np.sqrt(np.mean(np.sum((w - t) ** 2, axis=1)))) for k, t in templates.items()}
        best = min(dist, key=dist.get)
        if dist[best] < reject:
            return best
    return NO_GESTURE


def dynamic_scores(preds: list[str], labels: list[str]) -> dict:
    swipes = [c for c in DYNAMIC_GESTURES if c in labels]
    recall = {c: float(np.mean([p == c for p, l in zip(preds, labels) if l == c])) for c in swipes}
    neg = [p != NO_GESTURE for p, l in zip(preds, labels) if l not in DYNAMIC_GESTURES]
    return {"balanced_accuracy": float(np.mean(list(recall.values()))), "per_class_recall": recall,
            "false_activation_rate": float(np.mean(neg)) if neg else 0.0}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="gesturebot bench classification")
    p.add_argument("--data", default=str(SHARED), help="the shared real-hand data folder")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    if not Path(args.data).is_dir():
        print(f"gesturebot bench classification: no real-hand data at {args.data}")
        return 2
    from pipelines.commands.eval import static_metrics
    from pipelines.evaluation import datasets as DS
    from pipelines.evaluation.dynamic import evaluate
    from services.swipe_detector.model import default_model_path as swipe_model_path, load_model as load_swipe_model
    from services.static_classifier.model import StaticModel, default_model_path

    t0 = time.perf_counter()
    X, y, _ = DS.sfinge_static(args.data, "leap57")
    model = StaticModel.load(default_model_path("leap57"))
    classes = model.classes
    n_true = len(STATIC_GESTURES)
    static = {"ours": static_metrics(y, model.predict(X), classes, n_true),
              "baseline": static_metrics(y, threshold_classifier(X), list(STATIC_GESTURES) + [NO_GESTURE], n_true)}
    swipe_model = load_swipe_model(swipe_model_path())
    dynamic = {}
    for name in DS.REAL_SETS:
        trajs, labels, who, fps = DS.real_trajectories(args.data, name)
        ours = evaluate(swipe_model, trajs, labels, fps)
        base = dynamic_scores([euclidean_detector(t, fps) for t in trajs], labels)
        keep = ("balanced_accuracy", "per_class_recall", "false_activation_rate")
        dynamic[name] = {"ours": {k: ours[k] for k in keep}, "baseline": base, "n": len(trajs)}
        for part in DS.PARTS:       # the part learned from and the held-out part (SFINGE3D 19-36), apart
            tr, lab, _ = DS.select_part(name, trajs, labels, who, part)
            if not tr:
                continue
            r = evaluate(swipe_model, tr, lab, fps)
            dynamic[name][part] = {**{k: r[k] for k in keep}, "n": len(tr),
                                   "false_activations_by_motion": r["false_activations_by_motion"]}
    # The untouched test: online detection on SFINGE3D's unsegmented Sequences (rule in
    # pipelines/evaluation/sequences.py and docs/gestures.md).
    from pipelines.evaluation.sequences import evaluate_sequences

    seq = evaluate_sequences(swipe_model, DS.sfinge_sequences(args.data))
    rows = [("static, SFINGE3D held poses", f"{len(y)} frames", static["ours"]["balanced_accuracy"],
             static["baseline"]["balanced_accuracy"], "", f"{PAPER['static']['ours']} / {PAPER['static']['baseline']}")]
    for name, r in dynamic.items():
        rows.append((f"swipes, {name}", f"{r['n']} recordings", r["ours"]["balanced_accuracy"],
                     r["baseline"]["balanced_accuracy"],
                     f"{r['ours']['false_activation_rate']:.3f} / {r['baseline']['false_activation_rate']:.3f}",
                     f"{PAPER['dynamic']['ours']} / {PAPER['dynamic']['baseline']}"))
        for part in (p for p in DS.PARTS if p in r):
            q = r[part]
            rows.append((f"  {name}, {part} part", f"{q['n']} recordings", q["balanced_accuracy"], "",
                         f"{q['false_activation_rate']:.3f}", ""))
    rows.append(("swipes, SFINGE3D Sequences (online)", f"{len(seq['per_sequence'])} sequences, {seq['minutes']:.1f} min",
                 seq["balanced_accuracy"], "", f"{seq['false_activation_rate']:.3f} ({seq['false_activations']} / "
                 f"{seq['n_other_gestures']}; {seq['false_per_minute']:.2f}/min)", ""))
    text = table(("task, real data", "size", "ours BA", "baseline BA", "false act. ours / base",
                  "research system (own data)"), rows,
                 title="Gesture classification on real hands (static: trained on generated hands only; swipes: "
                       "'dev part' rows are the swipe net's own training data, its figures on unseen people are "
                       "the cross-validated ones of 'gesturebot train dynamic --cv')")
    text += "\n" + table(("static class", "ours", "thresholds"),
                         [(c, static["ours"]["per_class_recall"].get(c, float("nan")),
                           static["baseline"]["per_class_recall"].get(c, float("nan"))) for c in STATIC_GESTURES])
    for r in static.values():
        r.pop("confusion", None)
    seq_summary = {k: v for k, v in seq.items() if k != "per_sequence"}
    emit({"static": static, "dynamic": dynamic, "sequences": seq_summary, "wall_s": time.perf_counter() - t0}, args.json, text)
    return 0
