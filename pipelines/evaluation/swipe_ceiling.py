"""How far any swipe detector could go on SHREC'17's depth-camera skeletons: a ceiling probe.

``python -m pipelines.evaluation.swipe_ceiling [--data ../shared/data] [--seeds 2] [--epochs 60] [--plot PNG] [--json]``

The shipped detector decides online, on a stream, from the palm and the index tip. This probe is
given far more: each recording already cut to the gesture (the true start and end), all 14 classes
to choose among, and, in its second view, all 22 joints. It is a 1D convolutional net over the
recording resampled to 32 frames (positions from the first frame's palm, and velocities), trained
with the same leave-subjects-out folds as the detector (pipelines/training/dynamic.py ``fold_of``:
no net scores a subject it learned from), an ensemble of ``--seeds`` nets per fold. Scored as the
detector is, by subject: balanced accuracy over the four swipes (a swipe read as another class is
missed), false activations = the share of the ten other motions read as any swipe (drawn X, V, +
apart). What a segmented, whole-skeleton classifier cannot reach, an online detector on two points
will not either.
"""
from __future__ import annotations

import argparse
import sys
import time
from types import SimpleNamespace

import numpy as np
import torch

from pipelines.bench._report import emit, table
from pipelines.evaluation.datasets import DRAWN_SHAPES, SHREC_NAMES, SHREC_POINTS, shrec17_file
from pipelines.training.dynamic import fold_of
from schemas.gesture import DYNAMIC_GESTURES

FRAMES = 32
SWIPES = tuple(name for name, label in SHREC_NAMES.items() if label in DYNAMIC_GESTURES)   # SHREC'17 class names
DRAWN = tuple(name for name, label in SHREC_NAMES.items() if label in DRAWN_SHAPES)
PALM = SHREC_POINTS[0]
VIEWS = {"palm_tip": SHREC_POINTS, "skeleton": list(range(22))}


def load(data: str):
    with np.load(shrec17_file(data), allow_pickle=False) as z:
        frames, off = z["frames"].astype(np.float64), z["offsets"]
        names = [str(c) for c in z["class_names"]]
        labels = z["gesture"] - 1
        subjects = [f"s{int(s)}" for s in z["subject"]]
    seqs = [frames[off[i]:off[i + 1]] for i in range(len(labels))]
    return seqs, labels, subjects, names


def resample(seq: np.ndarray, n: int = FRAMES) -> np.ndarray:
    t = np.linspace(0, len(seq) - 1, n)
    i = np.floor(t).astype(int)
    j = np.minimum(i + 1, len(seq) - 1)
    w = (t - i)[:, None, None]
    return seq[i] * (1 - w) + seq[j] * w


def features(seqs: list[np.ndarray], joints: list[int]) -> np.ndarray:
    """(N, channels, FRAMES): each joint's position from the first frame's palm, and its velocity."""
    out = []
    for seq in seqs:
        r = resample(seq)
        pos = r[:, joints] - r[0, PALM]
        vel = np.diff(pos, axis=0, prepend=pos[:1])
        out.append(np.concatenate([pos.reshape(FRAMES, -1), vel.reshape(FRAMES, -1) * 10], axis=1).T)
    return np.asarray(out, dtype=np.float32)


def net(channels: int, classes: int) -> torch.nn.Module:
    return torch.nn.Sequential(
        torch.nn.Conv1d(channels, 64, 5, padding=2), torch.nn.ReLU(),
        torch.nn.Conv1d(64, 64, 5, padding=2), torch.nn.ReLU(), torch.nn.MaxPool1d(2),
        torch.nn.Conv1d(64, 128, 3, padding=1), torch.nn.ReLU(),
        torch.nn.AdaptiveMaxPool1d(1), torch.nn.Flatten(), torch.nn.Dropout(0.3), torch.nn.Linear(128, classes))


def augment(x: torch.Tensor, gen: torch.Generator) -> torch.Tensor:
    """Size 0.75-1.25x, a tilt about the vertical of +-15 deg, 3 mm of noise."""
    n, c, t = x.shape
    pts = x.view(n, c // 3, 3, t)
    angle = (torch.rand(n, generator=gen) - 0.5) * np.radians(30)
    cos, sin = torch.cos(angle)[:, None, None], torch.sin(angle)[:, None, None]
    px, py, pz = pts[:, :, 0], pts[:, :, 1], pts[:, :, 2]
    rotated = torch.stack([cos * px + sin * pz, py, -sin * px + cos * pz], dim=2)
    scale = 0.75 + 0.5 * torch.rand(n, 1, 1, 1, generator=gen)
    return (rotated * scale).view(n, c, t) + 0.003 * torch.randn(x.shape, generator=gen)


def fit(x: np.ndarray, y: np.ndarray, classes: int, seed: int, epochs: int) -> torch.nn.Module:
    torch.manual_seed(seed)
    gen = torch.Generator().manual_seed(seed)
    model = net(x.shape[1], classes)
    opt = torch.optim.Adam(model.parameters(), lr=2e-3, weight_decay=1e-4)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, epochs)
    xt, yt = torch.from_numpy(x), torch.from_numpy(y)
    for _ in range(epochs):
        model.train()
        for batch in torch.randperm(len(xt), generator=gen).split(64):
            opt.zero_grad()
            loss = torch.nn.functional.cross_entropy(model(augment(xt[batch], gen)), yt[batch], label_smoothing=0.1)
            loss.backward()
            opt.step()
        sched.step()
    return model.eval()


def share(values) -> float | None:
    """The mean, rounded; None for a subject with none of those recordings."""
    return round(float(np.mean(values)), 3) if len(values) else None


def score(pred: np.ndarray, labels: np.ndarray, subjects: list[str], names: list[str]) -> dict:
    swipe = [names.index(s) for s in SWIPES]
    drawn = [names.index(s) for s in DRAWN]
    fired = np.isin(pred, swipe)

    def figures(mask: np.ndarray) -> dict:
        recall = {s: float(np.mean(pred[mask & (labels == c)] == c)) for s, c in zip(SWIPES, swipe)
                  if np.any(mask & (labels == c))}
        other = mask & ~np.isin(labels, swipe + drawn)
        shapes = mask & np.isin(labels, drawn)
        return {"ba": share(list(recall.values())), "fa_other": share(fired[other]), "fa_drawn": share(fired[shapes]),
                "recall": {s: round(r, 3) for s, r in recall.items()}}

    who = np.asarray(subjects)
    by_subject = {s: figures(who == s) for s in sorted(set(subjects), key=lambda s: int(s[1:]))}
    return {"all": figures(np.ones(len(pred), bool)), "by_subject": by_subject,
            "subject_ba_min": min(f["ba"] for f in by_subject.values()),
            "subjects_ba_ge_097": sum(f["ba"] >= 0.97 for f in by_subject.values()),
            "accuracy_14": round(float(np.mean(pred == labels)), 3)}


def save_plot(result: dict, path: str) -> None:
    """Balanced accuracy by subject, one bar per view, the target's line across."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    views = result["views"]
    subjects = list(next(iter(views.values()))["by_subject"])
    fig, ax = plt.subplots(figsize=(10, 3.6))
    width = 0.8 / len(views)
    for k, (view, r) in enumerate(views.items()):
        ax.bar(np.arange(len(subjects)) + k * width, [r["by_subject"][s]["ba"] for s in subjects], width,
               label=f"{view}: BA {r['all']['ba']}, FA other {r['all']['fa_other']}, drawn {r['all']['fa_drawn']}")
    ax.axhline(0.97, color="k", lw=0.8, ls="--")
    ax.set_xticks(np.arange(len(subjects)) + 0.4 - width / 2, subjects)
    ax.set_ylim(0.5, 1.01)
    ax.set_ylabel("swipe balanced accuracy")
    ax.set_title("SHREC'17 ceiling probe by subject (segmented, 14 classes, leave-subjects-out); dashed: target", fontsize=9)
    ax.legend(fontsize=8, loc="lower left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m pipelines.evaluation.swipe_ceiling")
    ap.add_argument("--data", default="../shared/data")
    ap.add_argument("--seeds", type=int, default=2, help="nets per fold (their mean probability decides)")
    ap.add_argument("--epochs", type=int, default=60)
    ap.add_argument("--plot", metavar="PNG", help="balanced accuracy by subject, per view")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    seqs, labels, subjects, names = load(args.data)
    folds = fold_of([SimpleNamespace(source="SHREC17", subject=s) for s in subjects])
    result = {"data": "SHREC'17 training split, 20 subjects, 1,960 segmented recordings",
              "folds": "leave-subjects-out, 5 folds (fold_of)", "seeds": args.seeds, "views": {}}
    for view, joints in VIEWS.items():
        x = features(seqs, joints)
        prob = np.zeros((len(labels), len(names)))
        for fold in range(folds.max() + 1):
            t0 = time.perf_counter()
            train, test = folds != fold, folds == fold
            scale = float(np.abs(x[train]).max())  # one scale for every channel: augment rotates x and z together
            for seed in range(args.seeds):
                model = fit(x[train] / scale, labels[train], len(names), seed, args.epochs)
                with torch.no_grad():
                    prob[test] += torch.softmax(model(torch.from_numpy(x[test] / scale)), 1).numpy()
            print(f"[{view}] fold {fold + 1}/{folds.max() + 1}: {test.sum()} recordings scored "
                  f"({time.perf_counter() - t0:.0f} s)", file=sys.stderr, flush=True)
        result["views"][view] = score(prob.argmax(1), labels, subjects, names)
    if args.plot:
        save_plot(result, args.plot)
    rows = [[v, r["all"]["ba"], r["all"]["fa_other"], r["all"]["fa_drawn"], r["subject_ba_min"],
             r["subjects_ba_ge_097"], r["accuracy_14"], " ".join(f"{k[5:].lower()} {x}" for k, x in r["all"]["recall"].items())]
            for v, r in result["views"].items()]
    emit(result, args.json, table(["view", "swipe BA", "FA other", "FA drawn", "worst subject BA", "subjects >= 0.97",
                                   "14-class acc", "recall"], rows,
                                  "SHREC'17 ceiling probe: segmented recordings, 14 classes, by subject (leave-subjects-out)"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
