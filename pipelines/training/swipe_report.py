"""``gesturebot train dynamic``: learn the swipe detector; with ``--cv`` first measure it by
subject (leave-subjects-out folds, then personal calibration with k = 1, 2, 3 demonstrations of
each class, and each real subject's recordings joined into continuous motion: chains.py) into
out/swipe_cv.json and a printed summary."""
from __future__ import annotations

import json
import os
import time
from pathlib import Path

import msgspec

from services.swipe_detector.model import save_model

from . import dynamic as D
from .chains import cross_validated_chains

def _line(name: str, r: dict) -> str:
    return (f"  {name:28s} BA {r['balanced_accuracy']:.3f}  BA+none {r['balanced_accuracy_with_none']:.3f}  "
            f"FA {r['false_activation_rate']:.3f} (other {r['false_activation_rate_other']:.3f}, "
            f"drawn {r['false_activation_rate_drawn']:.3f})  swipes {r['n_swipes']}, others {r['n_negatives']}")


def markdown(report: dict) -> str:
    """The report as markdown tables: one row per subject, then the whole source."""
    def row(name, r):
        rec = r["per_class_recall"]
        cells = [f"{rec[c]:.2f}" if c in rec else "-" for c in ("swipe_left", "swipe_right", "swipe_up", "swipe_down")]
        return (f"| {name} | " + " | ".join(cells) + f" | {r['balanced_accuracy']:.3f} | {r['balanced_accuracy_with_none']:.3f} | "
                f"{r['false_activation_rate_other']:.3f} | {r['false_activation_rate_drawn']:.3f} |")
    head = ("| subject | left | right | up | down | BA | BA + none | FA other motions | FA drawn shapes |\n"
            "|---|---|---|---|---|---|---|---|---|")
    out = []
    for title, block in [(f"cross-validated, {src}", r) for src, r in report["by_source"].items()] + \
            [(f"SHREC17, calibrated with {k}", r) for k, r in report.get("calibration_SHREC17", {}).items()]:
        out += [f"#### {title}", "", head]
        out += [row(w, v) for w, v in block["subjects"].items()]
        out += [row("**all**", block["all"]), ""]
    return "\n".join(out)


def train_dynamic(data, out, seed: int = 0, n_augment: int = 3, cv: bool = False, progress: bool = True,
                  cache: str | None = None) -> int:
    """``cache``: a pickle of the extracted candidates (written when absent, read when present;
    only for re-fitting with the same data and stroke parameters)."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    t0 = time.perf_counter()
    recs, rows = D.cached_learning_set(data, cache, seed, n_augment, progress)
    print(f"{len(recs)} recordings, {sum(len(x.labels) for x in rows)} candidates ({time.perf_counter() - t0:.0f} s)")
    if cv:
        fold, preds, fold_trees = D.cross_validate(recs, rows, progress=progress)
        report = dict(protocol=f"leave-subjects-out, {D.FOLDS} folds over every source", by_source=D.by_subject(recs, preds))
        report["thresholds"] = D.threshold_sweep(recs, rows, fold, fold_trees)
        if any(r.source == "SHREC17" for r in recs):
            report["calibration_SHREC17"] = D.calibration_by_subject(recs, rows, fold, fold_trees)
        chained = [i for i, r in enumerate(recs) if r.parts is not None]      # the learning set's chains
        chains, chain_rows = [recs[i] for i in chained], [rows[i] for i in chained]
        report["chains"] = cross_validated_chains(recs, fold, chains, chain_rows, fold_trees, D.PARAMS)
        report["chain_thresholds"] = {
            f"{palm} / {tip}": {src: r["all"] for src, r in cross_validated_chains(
                recs, fold, chains, chain_rows, fold_trees, msgspec.structs.replace(D.PARAMS, p_fire=palm, p_fire_tip=tip)).items()}
            for palm, tip in D.THRESHOLDS}
        print("cross-validated (subjects never seen by the trees that scored them):")
        for src, r in report["by_source"].items():
            print(_line(src, r["all"]))
            worst = sorted(r["subjects"].items(), key=lambda kv: kv[1]["balanced_accuracy"])[:3]
            print("    worst subjects: " + ", ".join(f"{w} {v['balanced_accuracy']:.2f}/{v['false_activation_rate']:.2f}"
                                                    for w, v in worst))
        for pair, by_source in report["thresholds"].items():
            print(f"  thresholds palm / tip {pair}: " + ", ".join(
                f"{src} {r['balanced_accuracy']:.3f} / {r['false_activation_rate_other']:.3f} / "
                f"{r['false_activation_rate_drawn']:.3f}" for src, r in by_source.items() if src in ("SHREC17", "SFINGE3D"))
                + "; chains " + ", ".join(f"{src} {r['balanced_accuracy']:.3f} / {r['false_activation_rate']:.3f}"
                                          for src, r in report["chain_thresholds"][pair].items()))
        for src, r in report["chains"].items():
            a = r["all"]
            print(f"  {src + ' chains':28s} BA {a['balanced_accuracy']:.3f}  FA {a['false_activation_rate']:.3f} "
                  f"({a['false_activations']} of {a['n_other_gestures']} other motions; {r['chains']} chains, no rest between)")
        for k, r in report.get("calibration_SHREC17", {}).items():
            print(_line(f"SHREC17 calibrated {k}", r["all"]))
            print(_line("  same trials, not calibrated", r["uncalibrated"]))
        Path("out").mkdir(exist_ok=True)
        Path("out/swipe_cv.json").write_text(json.dumps(report, indent=1, sort_keys=True))
        Path("out/swipe_cv.md").write_text(markdown(report))
        print("wrote out/swipe_cv.json, out/swipe_cv.md")
    model = D.train(recs, rows, seed, progress=progress)
    model.meta["trained_in_s"] = round(time.perf_counter() - t0, 1)
    save_model(model, out)
    print(f"wrote {out} ({Path(out).stat().st_size // 1024} KiB)")
    return 0
