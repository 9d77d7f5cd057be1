"""Swipes: DTW on generated demonstrations of unseen users, the node, and real recordings."""
import numpy as np

from pipelines.evaluation.dynamic import detect, evaluate
from services.dtw_classifier.dtw import TemplateSet, default_templates_path, dtw_distance
from services.dtw_classifier.node import DtwClassifier
from services.hand_source.motion import NEGATIVE_MOTIONS, SWIPE_DIRS, Style, demo_trajectory


def test_dtw_distance_basics():
    a = np.linspace(0, 1, 20)[:, None] * np.array([1.0, 0, 0])
    assert dtw_distance(a, a, 6) == 0.0
    b = np.concatenate([np.zeros((5, 3)), a[::2][:15]])
    assert dtw_distance(a, b, 6) < dtw_distance(a, -a, 6)


def _generated(seed, kinds, reps=3):
    rng = np.random.default_rng(seed)
    trajs, labels = [], []
    for u in range(6):
        style = Style.sample(rng)
        for k in kinds:
            for _ in range(reps):
                _, pos, _, _ = demo_trajectory(k, rng, style, fps=60.0)
                trajs.append(pos)
                labels.append(k)
    return trajs, labels


def test_detects_generated_swipes_and_rejects_others():
    ts = TemplateSet.load(default_templates_path())
    trajs, labels = _generated(777, list(SWIPE_DIRS) + ["tap", "grab", "roll", "shake", "circle"])
    r = evaluate(ts, trajs, labels, 60.0)
    # Measured with the shipped templates: ~0.64 recall per swipe at <= 0.1 false activations
    # (the rejection threshold is set for <= 0.5 % false activations per window).
    assert r["balanced_accuracy"] >= 0.55, r["per_class_recall"]
    assert r["false_activation_rate"] <= 0.15, r["false_activations_by_motion"]


def test_node_rate_and_empty_frames():
    from runtime.node import Dispatcher
    from services.hand_source.node import HandSource, HandSourceConfig
    src = HandSource(HandSourceConfig(script="swipe right; wait 1", drop_rate=0.0, rate_hz=120))
    node = DtwClassifier()
    outs, frames, t = [], [], 0.0
    while t < 6.0:
        for _, f in src.tick(t):
            frames.append(f)
            outs += [m for _, m in node.handle("hand/frame", f)]
        t += 0.01
    seen = [f for f in frames if f.hands]
    span = seen[-1].stamp - seen[0].stamp
    assert len(outs) >= 9 * span                      # >= ~10 Hz while the hand is visible
    assert "swipe_right" in [o.label for o in outs]
    assert abs(sum(outs[-1].scores.values()) - 1) < 1e-6
    d = Dispatcher(node)
    assert d.deliver("hand/frame", b"junk") == [] and d.errors == {}


def test_real_swipes(shared_data):
    from pipelines.evaluation.datasets import gesturemidair_trajectories
    ts = TemplateSet.load(default_templates_path())
    tr, lab, _ = gesturemidair_trajectories(shared_data)
    r = evaluate(ts, tr, lab, 60.0)
    # Measured: balanced accuracy 0.93 on GestureMidAir swipes, false activations 0.45 on its drawn
    # shapes (issue targets 0.98 / 0.03 not met; see docs/gestures.md). Guard against regressions.
    assert r["balanced_accuracy"] >= 0.85
    assert r["false_activation_rate"] <= 0.55
