"""``gesturebot bench classifiers [--json] [--seconds S] [--data DIR]``: per-frame latency of the
static classifier and the swipe detector (swipe_detector node) (node.handle on decoded frames, one core), throughput with two hands
at 120 Hz, and, with real data present, the accuracy tables (SFINGE3D static; SHREC'17, GestureMidAir and
SFINGE3D swipes with the shipped model: figures on unseen people are the cross-validated ones of
``gesturebot train dynamic --cv``, docs/gestures.md)."""
from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

from ._report import emit, table


def _frames(seconds: float, rate: float, two_hands: bool):
    from services.hand_source.node import HandSource, HandSourceConfig

    src = HandSource(HandSourceConfig(script="five; swipe left; grab; swipe right; point 0.55,0,0 | two; three",
                                      rate_hz=rate, drop_rate=0.0, loop=True, start_delay_s=0.0))
    frames, t = [], 0.0
    while len(frames) < seconds * rate:
        frames += [m for _, m in src.tick(t) if m.hands]
        t += 0.05
    if two_hands:
        import msgspec
        for f in frames:
            left = msgspec.structs.replace(f.hands[0], side="left")
            f.hands = [f.hands[0], left]
    return frames


def _warm(node, frames) -> None:
    """The first frame handled before timing (the node compiled its kernels when made)."""
    node.handle("hand/frame", frames[0])


def _latency(node, frames) -> np.ndarray:
    out = np.empty(len(frames))
    for i, f in enumerate(frames):
        t0 = time.perf_counter()
        node.handle("hand/frame", f)
        out[i] = time.perf_counter() - t0
    return out * 1000.0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="gesturebot bench classifiers")
    p.add_argument("--json", action="store_true")
    p.add_argument("--seconds", type=float, default=10.0)
    p.add_argument("--data", default=str(Path(__file__).resolve().parents[3] / "shared" / "data"))
    args = p.parse_args(argv)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    try:
        import torch
        torch.set_num_threads(1)
    except ImportError:
        pass
    from services.swipe_detector.node import SwipeDetector
    from services.static_classifier.node import StaticClassifier

    rows, result = [], {"latency_ms": {}, "throughput": {}}
    for hands in (1, 2):
        frames = _frames(args.seconds, 120.0, hands == 2)
        for name, node in (("static_classifier", StaticClassifier()), ("swipe_detector", SwipeDetector())):
            _warm(node, frames)
            lat = _latency(node, frames)
            key = f"{name}_{hands}hand"
            result["latency_ms"][key] = dict(mean=float(lat.mean()), p50=float(np.median(lat)),
                                             p99=float(np.percentile(lat, 99)), max=float(lat.max()))
            rows.append([name, hands, len(frames), lat.mean(), np.median(lat), np.percentile(lat, 99), lat.max()])
    frames = _frames(args.seconds, 120.0, True)
    s, d = StaticClassifier(), SwipeDetector()
    _warm(d, frames)
    t0 = time.perf_counter()
    worst = 0.0
    for f in frames:
        a = time.perf_counter()
        s.handle("hand/frame", f)
        d.handle("hand/frame", f)
        worst = max(worst, time.perf_counter() - a)
    wall = time.perf_counter() - t0
    period = 1 / 120.0
    result["throughput"] = dict(frames=len(frames), seconds_of_data=len(frames) / 120.0, wall_s=wall,
                                realtime_factor=(len(frames) / 120.0) / wall, worst_frame_ms=worst * 1000,
                                frames_over_period=int(worst > period))
    text = table(["classifier", "hands", "frames", "mean ms", "p50 ms", "p99 ms", "max ms"], rows,
                 "per-frame latency, one core (node.handle on decoded HandFrames, 120 Hz operator data)")
    text += (f"\n\nboth classifiers, 2 hands x 120 Hz: {len(frames)} frames in {wall:.2f} s "
             f"({result['throughput']['realtime_factor']:.1f}x real time), worst frame {worst * 1000:.2f} ms "
             f"(budget {period * 1000:.2f} ms)")
    if Path(args.data).is_dir():
        text += "\n\n" + _accuracy(args.data, result)
    emit(result, args.json, text)
    return 0


def _accuracy(data: str, result: dict) -> str:
    from pipelines.commands.eval import static_metrics
    from pipelines.evaluation import datasets as DS
    from pipelines.evaluation.dynamic import evaluate
    from schemas.gesture import STATIC_GESTURES
    from services.static_classifier.model import StaticModel, default_model_path

    rows = []
    for layout in ("native", "leap57"):
        X, y, _ = DS.sfinge_static(data, layout)
        m = StaticModel.load(default_model_path(layout))
        r = static_metrics(y, m.predict(X), m.classes, len(STATIC_GESTURES))
        result[f"static_sfinge3d_{layout}"] = r
        rows.append([f"static {layout}", "SFINGE3D held poses", r["n"], r["balanced_accuracy"], "-"])
    for name in DS.REAL_SETS:
        tr, lab, _, fps = DS.real_trajectories(data, name)
        r = evaluate(None, tr, lab, fps)
        result[f"dynamic_{name.lower()}"] = r
        rows.append(["swipes", f"{name}, all (learned from, except SFINGE3D 19-36)", len(lab), r["balanced_accuracy"],
                     r["false_activation_rate"]])
    return table(["model", "data", "n", "balanced acc", "false act."], rows,
                 "accuracy on real hands (SFINGE3D: Caputo, Giachetti et al. 2020; GestureMidAir; SHREC'17: De Smedt et al. 2017)")
