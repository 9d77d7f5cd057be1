"""``gesturebot eval static|dynamic|datasets``: accuracy on real (or any) labelled data.

  gesturebot eval static --leap57 FILE.npz [--model M] [--calibration DEMOS.npz] [--json] [--plot PNG]
      toolbox-format file (X, y or X_test, y_test; labels 0..7 = grab, pinch, point, two, three,
      four, five, thumbsup) against the shipped leap57 model (trained on generated hands only);
      a file with ``groups`` (subject or recording per row) is also scored group by group;
      --calibration: with a personal profile fitted on one person's demonstrations (same format,
      label 8 = none for other hand shapes; services/static_classifier/profile.py)
  gesturebot eval dynamic --trajectories FILE.npz [--swipe-model M] [--calibration DEMOS.npz] [--json]
      palm (concatenated, m), offsets (N+1), labels (N), fps; streamed through the swipe_detector
      node: swipe recall, balanced accuracy, false activations on the other motions (and on drawn
      shapes apart); --calibration: the model first personalised with one person's
      demonstrations as templates (same format)
  gesturebot eval datasets [--data ../shared/data] [--out out/eval]
      build those files from SFINGE3D, SHREC'17 and GestureMidAir (kept outside the repository)
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np


def register(sub) -> None:
    p = sub.add_parser("eval", help="evaluate classifiers on labelled files")
    p.add_argument("what", choices=["static", "dynamic", "datasets"])
    p.add_argument("--leap57", metavar="FILE")
    p.add_argument("--trajectories", metavar="FILE")
    p.add_argument("--model", help="static model .npz (default data/models/static_leap57.npz)")
    p.add_argument("--swipe-model", help="swipe model .json (default data/models/swipe_detector.json)")
    p.add_argument("--calibration", metavar="DEMOS", help="one person's demonstrations: dynamic, a trajectories .npz; "
                                                               "static, a leap57 .npz (label 8: none)")
    p.add_argument("--plot", help="where to save the confusion-matrix plot (default out/<name>_confusion.png)")
    p.add_argument("--data", default=str(Path(__file__).resolve().parents[3] / "shared" / "data"))
    p.add_argument("--out", default="out/eval")
    p.add_argument("--json", action="store_true", help="print one JSON object as the last line")
    p.set_defaults(func=run)


def run(args) -> int:
    if args.what == "static":
        if not args.leap57:
            print("gesturebot eval static: --leap57 FILE.npz is required")
            return 2
        result = eval_static(args.leap57, args.model, args.plot, args.calibration)
    elif args.what == "dynamic":
        if not args.trajectories:
            print("gesturebot eval dynamic: --trajectories FILE.npz is required")
            return 2
        result = eval_dynamic(args.trajectories, args.swipe_model, args.calibration)
    else:
        result = build_datasets(args.data, args.out)
    report(result, args.json)
    return 0


def static_metrics(y: np.ndarray, pred: np.ndarray, classes: list[str], n_true: int) -> dict:
    cm = np.zeros((n_true, len(classes)), int)
    np.add.at(cm, (y, pred), 1)
    present = cm.sum(1) > 0
    recall = {classes[i]: float(cm[i, i] / cm[i].sum()) for i in range(n_true) if present[i]}
    return dict(balanced_accuracy=float(np.mean(list(recall.values()))), per_class_recall=recall,
                accuracy=float(np.mean(pred == y)), n=int(len(y)),
                confusion=dict(rows=classes[:n_true], cols=classes, counts=cm.tolist()))


def eval_static(path: str, model_path: str | None = None, plot: str | None = None,
                calibration: str | None = None) -> dict:
    from pipelines.commands.train import load_leap57
    from schemas.gesture import STATIC_GESTURES
    from services.static_classifier.model import StaticModel, default_model_path

    X, y = load_leap57(path, "test")
    model = StaticModel.load(model_path or default_model_path("leap57"))
    pred = model.predict(X, static_personal_term(calibration, model) if calibration else None)
    result = static_metrics(y, pred, model.classes, len(STATIC_GESTURES))
    groups = load_groups(path, len(y))
    if groups is not None:
        result["by_group"] = {str(k): {"balanced_accuracy": static_metrics(y[groups == k], pred[groups == k], model.classes,
                                                                           len(STATIC_GESTURES))["balanced_accuracy"],
                                       "n": int(np.sum(groups == k))} for k in np.unique(groups)}
    result.update(kind="static", file=str(path), model=str(model_path or default_model_path("leap57")),
                  calibration=calibration, model_trained_on=model.meta.get("sources"))
    result["plot"] = save_confusion_plot(result["confusion"], plot or f"out/{Path(path).stem}_confusion.png",
                                         f"{Path(path).name}: balanced accuracy {result['balanced_accuracy']:.3f}")
    return result


def static_personal_term(demos_path: str, model):
    """The personal term of a profile fitted on one person's demonstrations (a leap57 .npz)."""
    from pipelines.commands.train import load_leap57
    from services.static_classifier.profile import PersonalTerm, fit_profile

    X, y = load_leap57(demos_path, "train")
    return PersonalTerm(fit_profile(X, y, model.classes, model.layout, "calibration",
                                    meta={"demos": str(demos_path)}), model)


def load_groups(path: str, n: int) -> np.ndarray | None:
    """The file's ``groups`` (one per row), or None when it has none."""
    with np.load(path, allow_pickle=False) as z:
        if "groups" not in z:
            return None
        groups = np.asarray(z["groups"])
    if len(groups) != n:
        raise ValueError(f"{path}: groups has {len(groups)} entries for {n} rows")
    return groups


def eval_dynamic(path: str, model_path: str | None = None, calibration: str | None = None) -> dict:
    from pipelines.evaluation.datasets import read_trajectories
    from pipelines.evaluation.dynamic import evaluate
    from services.swipe_detector.model import default_model_path, load_model

    trajs, labels, fps = read_trajectories(path)
    model = load_model(model_path or default_model_path())
    if calibration:
        from pipelines.training.dynamic import Recording, personalise

        demos, demo_labels, demo_fps = read_trajectories(calibration)
        model = personalise(model, [Recording(p, demo_fps, lab, "calibration", "user")
                                    for p, lab in zip(demos, demo_labels)])
    result = evaluate(model, trajs, labels, fps)
    result.update(kind="dynamic", file=str(path), model=str(model_path or default_model_path()),
                  calibration=calibration, model_trained_on=model.meta.get("sources"))
    return result


def build_datasets(data: str, out: str) -> dict:
    from pipelines.evaluation import datasets as DS

    outd = Path(out)
    outd.mkdir(parents=True, exist_ok=True)
    X, y, g = DS.sfinge_static(data, "leap57")
    files = {"sfinge3d_static_leap57": str(DS.write_leap57(outd / "sfinge3d_static_leap57.npz", X, y, groups=g))}
    Xs, ys, gs = DS.shrec_static(data, "leap57")
    files["shrec17_static_leap57"] = str(DS.write_leap57(outd / "shrec17_static_leap57.npz", Xs, ys, groups=gs))
    tr, lab, who = DS.gesturemidair_trajectories(data)
    files["gesturemidair_trajectories"] = str(DS.write_trajectories(outd / "gesturemidair_trajectories.npz", tr, lab, 60.0, users=np.array(who)))
    tr, lab, who = DS.sfinge_trajectories(data)
    files["sfinge3d_trajectories"] = str(DS.write_trajectories(outd / "sfinge3d_trajectories.npz", tr, lab, 20.0))
    tr, lab, who, trial = DS.shrec17_trajectories(data)
    files["shrec17_train_trajectories"] = str(DS.write_trajectories(outd / "shrec17_train_trajectories.npz", tr, lab,
                                                                    30.0, subjects=np.array(who), trials=np.array(trial)))
    return dict(kind="datasets", files=files, static_frames=int(len(y)), shrec17_static_frames=int(len(ys)))


def save_confusion_plot(conf: dict, path: str, title: str) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cm = np.asarray(conf["counts"], float)
    norm = cm / np.maximum(cm.sum(1, keepdims=True), 1)
    fig, ax = plt.subplots(figsize=(7, 5.5))
    ax.imshow(norm, cmap="Blues", vmin=0, vmax=1)
    ax.set_xticks(range(len(conf["cols"])), conf["cols"], rotation=45, ha="right")
    ax.set_yticks(range(len(conf["rows"])), conf["rows"])
    for i in range(cm.shape[0]):
        for j in range(cm.shape[1]):
            if cm[i, j]:
                ax.text(j, i, int(cm[i, j]), ha="center", va="center", fontsize=7,
                        color="white" if norm[i, j] > 0.5 else "black")
    ax.set_xlabel("predicted")
    ax.set_ylabel("true")
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return str(path)


def report(result: dict, as_json: bool) -> None:
    kind = result.get("kind")
    if kind in ("static", "dynamic"):
        print(f"{result['file']}")
        for c, r in result["per_class_recall"].items():
            print(f"  recall {c:12s} {r:.4f}")
        print(f"  balanced accuracy {result['balanced_accuracy']:.4f}")
        if result.get("by_group"):
            print("  by group (balanced accuracy, frames): " + ", ".join(
                f"{k} {v['balanced_accuracy']:.3f} ({v['n']})" for k, v in result["by_group"].items()))
        if kind == "dynamic":
            print(f"  false activation rate {result['false_activation_rate']:.4f} "
                  f"({result['n_negatives']} non-swipe motions; drawn shapes {result['false_activation_rate_drawn']:.4f} "
                  f"of {result['n_drawn']}, the rest {result['false_activation_rate_other']:.4f})")
        conf = result["confusion"]
        print("  confusion (rows true, cols predicted): " + " ".join(f"{c[:6]:>6s}" for c in conf["cols"]))
        for name, row in zip(conf["rows"], conf["counts"]):
            print(f"  {name:>38s} " + " ".join(f"{v:6d}" for v in row))
        if result.get("plot"):
            print(f"  plot: {result['plot']}")
    else:
        for k, v in result.get("files", {}).items():
            print(f"{k}: {v}")
    if as_json:
        print(json.dumps(result, sort_keys=True))
