"""Personal static calibration measured by person on real held poses (docs/gestures.md).

    python -m pipelines.evaluation.static_calibration [--data ../shared/data] [--out out/static_calibration.json]

For every person, k = 1, 2, 3 demonstrations of each class are taken from that person's first
trials, a profile is fitted on them alone (services/static_classifier/profile.py) and it scores
the person's trials after the third, the same frames for every k and for the shipped model
zero-shot. The shipped models never see these data.

* SFINGE3D Dictionary held poses (Leap): the dataset gives no subject ids. Measured from the
  tracker's bone lengths, which stay constant within a session, instance numbers run by person
  in blocks of about six (the boundaries differ by a few instances between classes), so a person
  here is a block of six consecutive instances (1-6, ..., 31-36) and a trial is an instance. A
  block that straddles two people makes the figure conservative. SFINGE3D's own pinch (thumb
  meets index, others curled; no class of ours) gives the 'none' demonstrations (the first k
  instances of the block).
* SHREC'17 training subjects (depth camera): one class, the open hand (five), by subject; a
  trial is one recording, in the order they were made.

The profile's STRENGTH and BANDWIDTH were chosen on SFINGE3D instances 1-18 and SHREC'17's even
subjects; instances 19-36 and the odd subjects are reported apart as the figures nothing was
chosen on.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from schemas.gesture import NO_GESTURE, STATIC_GESTURES
from services.static_classifier.model import StaticModel, default_model_path
from services.static_classifier.profile import PersonalTerm, fit_profile

KS = (1, 2, 3)
SFINGE_BLOCK = 6
SFINGE_NONE = {6: ("grab", 0.40, 0.75)}   # SFINGE3D pinch, read with the held-pose rule, relabelled none


def balanced_accuracy(y: np.ndarray, pred: np.ndarray) -> tuple[float, dict]:
    recall = {STATIC_GESTURES[c]: float(np.mean(pred[y == c] == c)) for c in np.unique(y)}
    return float(np.mean(list(recall.values()))), recall


def first_trials(y: np.ndarray, person: np.ndarray, trial: np.ndarray, k: int) -> np.ndarray:
    """Frames of each person's first k trials of each class."""
    mask = np.zeros(len(y), bool)
    for p in np.unique(person):
        for c in np.unique(y[person == p]):
            sel = (person == p) & (y == c)
            mask |= sel & np.isin(trial, np.unique(trial[sel])[:k])
    return mask


def by_person(model: StaticModel, X, y, person, trial, none=None, ks=KS, **fit) -> dict:
    """Zero-shot and calibrated balanced accuracy of each person's trials after the max(ks)-th.
    ``none``: (X, person, trial) of other hand shapes, demonstrated as ``none`` alongside."""
    none_class = model.classes.index(NO_GESTURE)
    test = ~first_trials(y, person, trial, max(ks))
    zero = model.predict(X)
    out = {"zero_shot": _scores(y, zero, person, test)}
    for k in ks:
        pred = zero.copy()
        for p in np.unique(person[test]):
            demo = first_trials(y, person, trial, k) & (person == p)
            Xd, yd = X[demo], y[demo]
            if none is not None:
                nd = first_trials(np.zeros(len(none[1]), int), none[1], none[2], k) & (none[1] == p)
                Xd, yd = np.concatenate([Xd, none[0][nd]]), np.concatenate([yd, np.full(int(nd.sum()), none_class)])
            term = PersonalTerm(fit_profile(Xd, yd, model.classes, model.layout, "evaluation", **fit), model)
            rows = test & (person == p)
            pred[rows] = model.predict(X[rows], term)
        out[f"k{k}"] = _scores(y, pred, person, test)
    return out


def _scores(y, pred, person, test) -> dict:
    ba, recall = balanced_accuracy(y[test], pred[test])
    persons = {str(p): balanced_accuracy(y[test & (person == p)], pred[test & (person == p)])[0]
               for p in np.unique(person[test])}
    return dict(balanced_accuracy=ba, per_class_recall=recall, n=int(test.sum()), by_person=persons,
                person_min=min(persons.values()), person_median=float(np.median(list(persons.values()))))


def measure(data: str, layouts=("leap57", "native"), **fit) -> dict:
    from pipelines.evaluation import datasets as DS

    result = {}
    for layout in layouts:
        model = StaticModel.load(default_model_path(layout))
        X, y, inst = DS.sfinge_static(data, layout)
        Xn, _, inst_n = DS.sfinge_static(data, layout, mapping=SFINGE_NONE)
        Xs, ys, rec = DS.shrec_static(data, layout, by_recording=True)
        for part, a, b in (("", 1, 36), (" 19-36", 19, 36)):      # 1-18 chose STRENGTH and BANDWIDTH
            rows, rows_n = (inst >= a) & (inst <= b), (inst_n >= a) & (inst_n <= b)
            result[f"sfinge3d{part} {layout}"] = by_person(
                model, X[rows], y[rows], (inst[rows] - 1) // SFINGE_BLOCK + 1, inst[rows],
                none=(Xn[rows_n], (inst_n[rows_n] - 1) // SFINGE_BLOCK + 1, inst_n[rows_n]), **fit)
        for part, parity in (("", None), (" odd subjects", 1)):   # the even subjects chose them too
            rows = np.ones(len(ys), bool) if parity is None else (rec // 10000) % 2 == parity
            result[f"shrec17{part} {layout}"] = by_person(model, Xs[rows], ys[rows], rec[rows] // 10000, rec[rows], **fit)
    return result


def table(result: dict) -> str:
    lines = ["| data, layout | frames scored | zero-shot BA | k=1 | k=2 | k=3 | person min zero-shot / k=1 / k=3 |",
             "|---|---|---|---|---|---|---|"]
    for name, r in result.items():
        lines.append(f"| {name} | {r['zero_shot']['n']} | {r['zero_shot']['balanced_accuracy']:.3f} | "
                     + " | ".join(f"{r[f'k{k}']['balanced_accuracy']:.3f}" for k in KS)
                     + f" | {r['zero_shot']['person_min']:.3f} / {r['k1']['person_min']:.3f} / {r['k3']['person_min']:.3f} |")
    lines += ["", "| data, layout | " + " | ".join(STATIC_GESTURES) + " |", "|---|" + "---|" * len(STATIC_GESTURES)]
    for name, r in result.items():
        for key in ("zero_shot", "k1", "k3"):
            rec = r[key]["per_class_recall"]
            lines.append(f"| {name} {key} | " + " | ".join(f"{rec[c]:.2f}" if c in rec else "" for c in STATIC_GESTURES) + " |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=str(Path(__file__).resolve().parents[3] / "shared" / "data"))
    ap.add_argument("--out", default="out/static_calibration.json")
    args = ap.parse_args(argv)
    result = measure(args.data)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(result, indent=1, sort_keys=True))
    print(table(result))
    print(f"written to {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
