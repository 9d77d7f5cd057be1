"""Swipes: the stroke detector on generated demonstrations of unseen users, the operator's own
swipes (direction in the sensor frame), the node, and real recordings."""
import numpy as np

from pipelines.evaluation.dynamic import evaluate
from services.dtw_classifier.dtw import (TemplateSet, default_templates_path, dtw_distance, load_swipe_model,
                                         make_detector)
from services.dtw_classifier.node import DtwClassifier
from services.hand_source.motion import SWIPE_DIRS, SWIPE_VARIANTS, Style, demo_trajectory


def test_dtw_distance_basics():
    a = np.linspace(0, 1, 20)[:, None] * np.array([1.0, 0, 0])
    assert dtw_distance(a, a, 6) == 0.0
    b = np.concatenate([np.zeros((5, 3)), a[::2][:15]])
    assert dtw_distance(a, b, 6) < dtw_distance(a, -a, 6)


NEGATIVES = ["tap", "grab", "roll", "shake", "circle", "wave", "push", "rectangle", "star", "scratch"]


def _generated(seed, users=6):
    rng = np.random.default_rng(seed)
    trajs, labels = [], []
    for _ in range(users):
        style = Style.sample(rng)
        for k in SWIPE_DIRS:
            for v in SWIPE_VARIANTS:        # plain, wind-up, rise, return, back-and-down
                trajs.append(demo_trajectory(k, rng, style, fps=60.0, variant=v)[1])
                labels.append(k)
        for k in NEGATIVES:
            trajs.append(demo_trajectory(k, rng, style, fps=60.0)[1])
            labels.append(k)
    return trajs, labels


def test_detects_generated_swipes_and_rejects_others():
    model = load_swipe_model(default_templates_path())
    trajs, labels = _generated(777)
    r = evaluate(model, trajs, labels, 60.0)
    # Measured with the shipped model (users never seen in training): 0.967 balanced accuracy,
    # 0.033 false activations (star 0.17, scratch 0.17; taps, grabs, rolls, shakes, circles 0).
    assert r["balanced_accuracy"] >= 0.9, r["per_class_recall"]
    assert r["false_activation_rate"] <= 0.08, r["false_activations_by_motion"]
    fa = r["false_activations_by_motion"]
    assert all(fa[k] == 0.0 for k in ("tap", "grab", "roll", "shake", "push")), fa


def _operator_swipes(direction, seeds):
    from services.hand_source.operator import Operator
    from services.hand_source.script import parse
    model = load_swipe_model(default_templates_path())
    out = []
    for seed in seeds:
        op, det = Operator(parse(f"swipe {direction}"), seed=seed), make_detector(model)
        t, due, fired = 0.0, 0.0, []
        while t < 8.0 and not op.done:
            k = op.state(t)
            if k is not None:
                det.push(t, k.palm)
                if t >= due:
                    due += 0.1
                    f = det.decide(t)[0]
                    if f != "none":
                        fired.append(f)
            t += 1 / 120
        out.append(fired)
    return out


def test_operator_swipe_direction_in_sensor_frame():
    # The simulated operator first moves the hand half a stroke the other way (a wind-up), then
    # swipes; Leap x is the user's right. The wind-up must not fire as the opposite swipe.
    for d in ("left", "right"):
        fired = _operator_swipes(d, range(12))
        first = [f[0] for f in fired if f]
        assert first.count(f"swipe_{d}") >= 10, fired
        assert sum(f"swipe_{d}" not in f for f in fired) <= 1, fired


def test_dtw_template_sets_still_load():
    q = np.linspace(0, 1, 20)[:, None] * np.array([1.0, 0, 0])
    ts = TemplateSet(np.stack([q - 0.5, 0.5 - q]), ["swipe_right", "swipe_left"], threshold=0.5, temperature=0.05)
    det = make_detector(ts)
    for i in range(200):
        det.push(i / 100, (0.15 * min(max(i - 60, 0), 40) / 40, 0.2, 0.0))
    assert det.decide(2.0)[0] in ("swipe_right", "none")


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


def test_stroke_shape_features():
    from services.dtw_classifier.strokes import speed_dip, wiggle
    s = np.linspace(0, 1, 30)
    m = s ** 3 * (10 - 15 * s + 6 * s * s)                   # minimum-jerk timing: one bell
    line = np.stack([0.2 * m, 0 * m, 0 * m], 1)
    arc = np.stack([0.2 * m, 0.05 * np.sin(np.pi * m), 0 * m], 1)
    curly = np.stack([0.2 * m, 0.02 * np.sin(3 * np.pi * m), 0 * m], 1)   # bulges out, in, out
    assert wiggle(line) < 1e-9 and wiggle(arc) < 0.01 and wiggle(curly) > 0.045
    assert speed_dip(line) > 0.95
    twice = np.concatenate([line, line[1:] + line[-1]])      # two strokes, a stop between
    assert speed_dip(twice) < 0.1


def _bracket(rng, hook=0.04, down=0.15, fps=60.0):
    """A drawn square bracket: a short stroke sideways, down, sideways back (minimum-jerk pieces)."""
    def piece(v, dur):
        s = np.linspace(0, 1, int(dur * fps))
        return (s ** 3 * (10 - 15 * s + 6 * s * s))[:, None] * np.asarray(v)[None]
    path = [np.zeros((30, 3))]
    for v, dur in (((-hook, 0, 0), 0.3), ((0, -down, 0), 0.7), ((hook, 0, 0), 0.3)):
        path.append(path[-1][-1] + piece(v, dur))
    path.append(np.repeat(path[-1][-1:], 60, 0))
    return np.concatenate(path) + rng.normal(0, 0.0005, (sum(len(q) for q in path), 3))


def test_drawn_bracket_is_not_a_swipe():
    # the hook leading into the vertical stroke is a corner of a drawing (18 % of its length counts)
    model = load_swipe_model(default_templates_path())
    rng = np.random.default_rng(3)
    r = evaluate(model, [_bracket(rng) for _ in range(5)], ["bracket"] * 5, 60.0)
    assert r["false_activation_rate"] == 0.0


def test_real_swipes(shared_data):
    from pipelines.evaluation.datasets import real_trajectories, select_part
    model = load_swipe_model(default_templates_path())
    # Measured (docs/gestures.md; development part = GestureMidAir users andrea chiara claudio
    # elena elenaf, SFINGE3D instances 1-18: the context net learned from it, so "dev" here is
    # its training data; 6-fold cross-validated 1.000 / 0.008 and 0.944 / 0.009):
    #   GestureMidAir all 0.893 / 0.000 false activations, dev 1.000 / 0.000, held out 0.833 / 0.000
    #   SFINGE3D      all 0.847 / 0.023,                   dev 1.000 / 0.000, held out 0.694 / 0.046
    # The targets (0.98 / 0.03) are not met on held-out data. These guard against regressions.
    for name, ba, fa in (("GestureMidAir", 0.85, 0.03), ("SFINGE3D", 0.80, 0.05)):
        tr, lab, who, fps = real_trajectories(shared_data, name)
        r = evaluate(model, tr, lab, fps)
        assert r["balanced_accuracy"] >= ba and r["false_activation_rate"] <= fa, (name, r)
        tr, lab, _ = select_part(name, tr, lab, who, "dev")
        r = evaluate(model, tr, lab, fps)
        assert r["balanced_accuracy"] >= 0.95 and r["false_activation_rate"] <= 0.03, (name, r)


def test_real_sequences(shared_data):
    # SFINGE3D's unsegmented Sequences, online (the untouched test, evaluated once with the model
    # frozen: 0.461 balanced accuracy, 42 false activations / 240 other gestures = 0.175, 1.8 a
    # minute; rule in pipelines/evaluation/sequences.py). A regression guard only.
    from pipelines.evaluation.datasets import sfinge_sequences
    from pipelines.evaluation.sequences import evaluate_sequences
    r = evaluate_sequences(load_swipe_model(default_templates_path()), sfinge_sequences(shared_data))
    assert r["n_other_gestures"] == 240 and r["n_swipes"] == {"swipe_left": 23, "swipe_right": 15}
    assert r["balanced_accuracy"] >= 0.40 and r["false_activation_rate"] <= 0.22, r["false_by_context"]


def test_sequence_scoring_rule():
    # docs/gestures.md "Untouched test": a hit starts within [start - 1 s, end] and fires by end + 1.5 s;
    # each annotated swipe is hit once; every other detection is a false activation
    from pipelines.evaluation.sequences import score
    truth = [("swipe_left", 2.0, 3.0), ("grab", 5.0, 6.0), ("swipe_right", 8.0, 9.0)]
    det = [("swipe_left", 3.6, 1.5), ("swipe_left", 3.8, 2.5), ("swipe_up", 5.5, 5.2),
           ("swipe_left", 9.5, 8.2), ("swipe_right", 11.0, 8.5)]
    hit, false = score(det, truth)
    assert hit == [True, False, False]
    assert [f[1] for f in false] == [3.8, 5.5, 9.5, 11.0]
