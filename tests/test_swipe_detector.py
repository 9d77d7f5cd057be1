"""Swipes: the stroke detector on generated demonstrations of unseen users, the operator's own
swipes (direction in the sensor frame), the node, and real recordings."""
import numpy as np

import msgspec
import pytest

from pipelines.evaluation.dynamic import evaluate, replay, swipe_node
from services.swipe_detector.dtw import dtw_distance
from services.swipe_detector.model import ModelError, default_model_path, load_model, save_model
from services.swipe_detector.node import SwipeDetector, SwipeDetectorConfig
from services.swipe_detector.strokes import CONTEXT_FEATURES
from people.motion import SWIPE_DIRS, SWIPE_VARIANTS, Style, demo_trajectory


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
    trajs, labels = _generated(777)
    r = evaluate(None, trajs, labels, 60.0)
    # Measured with the shipped model (v5, users never seen in training): 0.892 balanced accuracy
    # (up 0.93, down 1.00, left 0.83, right 0.80: it fires from p 0.7, chosen on real people), 0.017
    # false activations (star 0.17; every other motion 0). v4.1: 0.858 / 0.017; v4: 0.875 / 0.017;
    # v3 (p 0.5): 0.942 / 0.050.
    assert r["balanced_accuracy"] >= 0.85, r["per_class_recall"]
    assert r["false_activation_rate"] <= 0.05, r["false_activations_by_motion"]
    fa = r["false_activations_by_motion"]
    assert all(fa[k] == 0.0 for k in ("tap", "grab", "roll", "shake", "push")), fa


def _operator_swipes(direction, seeds):
    from pipelines.training.dynamic import operator_recordings
    node = swipe_node()
    out = []
    for seed in seeds:
        rec, = operator_recordings([seed], scripts=[(f"swipe {direction}", f"swipe_{direction}")])
        out.append([g.label for g in replay(node, rec.pos, rec.fps) if g.label != "none"])
    return out


OPPOSITE = {"left": "right", "right": "left", "up": "down", "down": "up"}


@pytest.mark.parametrize("direction", ["up", "down"])
def test_the_operators_swipe_is_learned_from_its_own_stroke_not_the_hand_entering_or_leaving(direction):
    # The operator reports when its swipe stroke runs; training's positives are the judged strokes
    # of that direction inside it. Measured: the old rule (the most forceful stroke of the swipe's
    # direction) took the hand rising into view (t < 1.2 s) as swipe_up's positive, and the hand
    # lowering away at the end as swipe_down's.
    from pipelines.training.dynamic import candidate_rows, operator_recordings
    for seed in range(3):
        rec, = operator_recordings([seed], scripts=[(f"swipe {direction}", f"swipe_{direction}")])
        s0, s1 = rec.span
        assert 1.0 < s0 < s1 < len(rec.pos) / rec.fps - 0.5          # after the hand enters, before it leaves
        rows = candidate_rows(rec)
        pos = rows.spans[rows.positive]
        assert len(pos) and all(t0 - 0.5 < s1 and t1 > s0 for t0, t1 in pos), (rec.span, rows.spans, rows.labels)
        outside = [k for k, (t0, t1) in enumerate(rows.spans)
                   if rows.labels[k] == rec.label and (t1 <= s0 or t0 - 0.5 >= s1)]     # entering or leaving
        assert outside and not rows.positive[outside].any()


@pytest.mark.parametrize("d, fired_in", [("left", 11), ("right", 11), ("up", 8), ("down", 11)])
def test_operator_swipe_direction_in_sensor_frame(d, fired_in):
    # The simulated operator first moves the hand half a stroke the other way (a wind-up), then
    # swipes; Leap x is the user's right. Measured with the shipped model (v5) over seeds 0-11:
    # the commanded swipe fires in 11 of 12 in every direction (v4.1: 12 of 12; v4: 12 / 11 / 8 / 12,
    # its slowest up swipes judged below p 0.7), the wind-up never fires first (v4.1: once, right),
    # and no other direction ever fires.
    fired = _operator_swipes(d, range(12))
    assert sum(f"swipe_{d}" in f for f in fired) >= fired_in, fired
    assert sum(f[:1] == [f"swipe_{OPPOSITE[d]}"] for f in fired) <= 2, fired
    assert all(set(f) <= {f"swipe_{d}", f"swipe_{OPPOSITE[d]}"} for f in fired), fired


def test_model_file_is_versioned(tmp_path):
    model = load_model(default_model_path())
    assert model.version == 5 and model.trees is not None
    bad = msgspec.json.decode(msgspec.json.encode(model))
    bad["version"] = 3                                      # the previous detector's files (54 features)
    (tmp_path / "v3.json").write_bytes(msgspec.json.encode(bad))
    with pytest.raises(ModelError, match="version 3 is not supported"):
        load_model(tmp_path / "v3.json")
    (tmp_path / "other.json").write_bytes(b'{"format": "something else", "version": 3}')
    with pytest.raises(ModelError, match="is not 'gesturebot.swipe_detector'"):
        load_model(tmp_path / "other.json")
    bad["version"] = 4                                      # v4.1's files: a net, not trees
    (tmp_path / "v4.json").write_bytes(msgspec.json.encode(bad))
    with pytest.raises(ModelError, match="version 4 is not supported"):
        load_model(tmp_path / "v4.json")
    bad["version"] = 5
    bad["trees"]["feature"][0][0] = len(CONTEXT_FEATURES)   # a test of a feature the code does not compute
    (tmp_path / "tree.json").write_bytes(msgspec.json.encode(bad))
    with pytest.raises(ModelError, match="tree.json: a tree tests a feature outside"):
        load_model(tmp_path / "tree.json")
    bad["trees"]["feature"][0][0] = 0
    bad["trees"]["value"][3] = bad["trees"]["value"][3][:-1]
    (tmp_path / "leaves.json").write_bytes(msgspec.json.encode(bad))
    with pytest.raises(ModelError, match="leaves.json: a tree of depth"):
        load_model(tmp_path / "leaves.json")
    bad["trees"] = model.trees
    bad["features"] = bad["features"][:-1]
    (tmp_path / "feat.json").write_bytes(msgspec.json.encode(bad))
    with pytest.raises(ModelError, match="other features"):
        load_model(tmp_path / "feat.json")
    bad["features"] = list(CONTEXT_FEATURES)
    bad["templates"] = [{"label": "swipe_up", "swipe": True, "features": [0.0] * 3}]
    (tmp_path / "templ.json").write_bytes(msgspec.json.encode(bad))
    with pytest.raises(ModelError, match=f"a template does not have {len(CONTEXT_FEATURES)} features"):
        load_model(tmp_path / "templ.json")
    save_model(model, tmp_path / "same.json")
    assert load_model(tmp_path / "same.json") == model


def test_node_records_what_it_judges():
    # training reads the very candidates the node judges: every one past the gates, in order
    from pipelines.training.dynamic import extraction_model
    rng = np.random.default_rng(5)
    pos = demo_trajectory("swipe_left", rng, Style.sample(rng), fps=60.0)[1]
    node = swipe_node(extraction_model(), record_candidates=True)
    fired = [g.label for g in replay(node, pos, 60.0) if g.label != "none"]
    assert fired == [] and node.candidates                  # no trees: judged, never fired
    assert any(c.label == "swipe_left" for c in node.candidates)
    assert all(c.probability == 0.0 and c.features.shape == (len(CONTEXT_FEATURES),) for c in node.candidates)


def test_node_rate_and_empty_frames():
    from runtime.node import Dispatcher
    from services.hand_source.node import HandSource, HandSourceConfig
    src = HandSource(HandSourceConfig(script="swipe right; wait 1", drop_rate=0.0, rate_hz=120))
    node = SwipeDetector()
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
    from services.swipe_detector.strokes import speed_dip, wiggle
    s = np.linspace(0, 1, 30)
    m = s ** 3 * (10 - 15 * s + 6 * s * s)                   # minimum-jerk timing: one bell
    line = np.stack([0.2 * m, 0 * m, 0 * m], 1)
    arc = np.stack([0.2 * m, 0.05 * np.sin(np.pi * m), 0 * m], 1)
    curly = np.stack([0.2 * m, 0.02 * np.sin(3 * np.pi * m), 0 * m], 1)   # bulges out, in, out
    assert wiggle(line) < 1e-9 and wiggle(arc) < 0.01 and wiggle(curly) > 0.045
    assert speed_dip(line) > 0.95
    twice = np.concatenate([line, line[1:] + line[-1]])      # two strokes, a stop between
    assert speed_dip(twice) < 0.1


def test_stroke_profile_features():
    # turning: 0 along a line, about pi for a stroke and its return, about 2 pi around a circle;
    # the stroke frame is orthonormal with its first row the stroke's direction
    from services.swipe_detector.strokes import stroke_frame, turning
    s = np.linspace(0, 1, 16)[:, None]
    line = s * np.array([0.2, 0.0, 0.0])
    back = np.concatenate([line, line[::-1][1:] + np.array([0.0, 0.01, 0.0])])
    a = 2 * np.pi * s[:, 0]
    circle = 0.1 * np.stack([np.cos(a), np.sin(a), 0 * a], 1)
    assert turning(line, 0.005) < 1e-6
    assert abs(turning(back, 0.005) - np.pi) < 0.3
    assert abs(turning(circle, 0.005) - 2 * np.pi) < 0.5
    d = np.array([0.6, -0.7, 0.3]) / np.linalg.norm([0.6, -0.7, 0.3])
    F = stroke_frame(d)
    assert np.allclose(F @ F.T, np.eye(3)) and np.allclose(F[0], d) and abs(F[1, 2]) < 1e-12


def test_resampled_window_follows_the_stroke():
    # a plain left swipe of the palm: its window goes from rest (along 0 at the start) to about one
    # stroke length along it, never far across; the speed profile is a bell peaking inside
    from pipelines.training.dynamic import extraction_model
    rng = np.random.default_rng(11)
    pos = demo_trajectory("swipe_left", rng, Style.sample(rng), fps=60.0, variant="plain")[1]
    node = swipe_node(extraction_model(), record_candidates=True)
    replay(node, pos, 60.0)
    c = max((c for c in node.candidates if c.label == "swipe_left"), key=lambda c: c.features[0])
    f = dict(zip(CONTEXT_FEATURES, c.features))
    assert abs(f["own0_along"]) < 0.3 and 0.8 < f[f"own{9}_along"] < 1.3, f
    assert max(abs(f[f"own{i}_across"]) for i in range(10)) < 0.3
    assert 0.1 < f["peak_at"] < 0.9 and f["turning"] < 0.5 and 0.3 < f["mean_speed_ratio"] < 1.0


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
    rng = np.random.default_rng(3)
    r = evaluate(None, [_bracket(rng) for _ in range(5)], ["bracket"] * 5, 60.0)
    assert r["false_activation_rate"] == 0.0


def test_real_swipes(shared_data):
    from pipelines.evaluation.datasets import real_trajectories
    # The shipped model on the Leap sets (docs/gestures.md). It learned from GestureMidAir and
    # SFINGE3D 1-18, so these guard against regressions; the figures on unseen people are the
    # cross-validated ones of `gesturebot train dynamic --cv`. Measured (v5): GestureMidAir 0.929 /
    # 0.003 false activations, SFINGE3D all 0.972 / 0.019, its held-out instances 19-36 0.944 / 0.037
    # (v4.1: 0.929 / 0.000, 0.903 / 0.023, 0.806 / 0.037).
    for name, ba, fa in (("GestureMidAir", 0.89, 0.04), ("SFINGE3D", 0.85, 0.08)):
        tr, lab, who, fps = real_trajectories(shared_data, name)
        r = evaluate(None, tr, lab, fps)
        assert r["balanced_accuracy"] >= ba and r["false_activation_rate"] <= fa, (name, r)


def test_real_sequences(shared_data):
    # SFINGE3D's unsegmented Sequences, online (never learned from; evaluated once per shipped
    # model, frozen: v5 0.967 balanced accuracy, 45 false activations / 240 other gestures =
    # 0.188, 2.0 a minute; v4.1 1.000 / 0.142; v4 0.835 / 0.063; rule in
    # pipelines/evaluation/sequences.py). A regression guard only.
    from pipelines.evaluation.datasets import sfinge_sequences
    from pipelines.evaluation.sequences import evaluate_sequences
    r = evaluate_sequences(None, sfinge_sequences(shared_data))
    assert r["n_other_gestures"] == 240 and r["n_swipes"] == {"swipe_left": 23, "swipe_right": 15}
    assert r["balanced_accuracy"] >= 0.74 and r["false_activation_rate"] <= 0.21, r["false_by_context"]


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


def test_calibration_keeps_the_demonstrated_strokes_as_templates():
    # a person's demonstrations: their swipe strokes become swipe templates, every other stroke an
    # "other" template; the trees stay as shipped
    from pipelines.training.dynamic import TEMPLATE_WEIGHT, Recording, first_trials, personalise
    base = load_model(default_model_path())
    rng = np.random.default_rng(11)
    style = Style.sample(rng)
    demos = [Recording(demo_trajectory(k, rng, style, fps=60.0)[1], 60.0, k, "calibration", "me", trial=i)
             for k in ("swipe_left", "swipe_up", "shake") for i in range(2)]
    personal = personalise(base, demos)
    assert personal.meta["personalised"]["recordings"] == 6 and personal.meta["personalised"]["positives"] >= 3
    assert personal.trees == base.trees and personal.params == base.params
    assert personal.template_weight == TEMPLATE_WEIGHT > 0
    swipes = {t.label for t in personal.templates if t.swipe}
    assert swipes == {"swipe_left", "swipe_up"} and any(not t.swipe for t in personal.templates)
    with pytest.raises(ValueError, match="no swipe stroke"):
        personalise(base, [d for d in demos if d.label == "shake"])
    demo, rest = first_trials(demos, 1)
    assert [demos[i].trial for i in demo] == [0, 0, 0] and len(rest) == 3


def test_shrec17_reader(shared_data):
    from pipelines.evaluation.datasets import real_trajectories, shrec17_trajectories
    tr, lab, who, trial = shrec17_trajectories(shared_data)
    assert len(tr) == 1960 and len(set(who)) == 20
    assert {"swipe_left", "swipe_right", "swipe_up", "swipe_down", "drawn_x", "drawn_v", "drawn_plus"} <= set(lab)
    # axes as the Leap's: a swipe left moves -x, a swipe up +y (palm joint, metres)
    assert all(t.shape[1:] == (2, 3) for t in tr)            # palm and index tip
    left = [t[:, 0] for t, l in zip(tr, lab) if l == "swipe_left"]
    up = [t[:, 0] for t, l in zip(tr, lab) if l == "swipe_up"]
    assert np.median([t[:, 0].argmin() > t[:, 0].argmax() for t in left]) == 1.0
    assert np.median([t[:, 1].argmax() > t[:, 1].argmin() for t in up]) == 1.0
    assert 0.05 < np.median([np.ptp(t, axis=0).max() for t in left]) < 0.5
    hand = np.linalg.norm(np.concatenate([t[:, 1] - t[:, 0] for t in tr[:50]]), axis=1)
    assert 0.05 < np.median(hand) < 0.15                    # the tip sits a hand's length from the palm
    assert real_trajectories(shared_data, "SHREC17")[3] == 30.0


def test_profile_applies_to_its_sensor_only(tmp_path, caplog):
    from services.swipe_detector.model import load_profile
    from services.swipe_detector.node import SwipeDetectorConfig
    from schemas.hand import HandFrame
    from pipelines.evaluation.dynamic import _HAND
    base = load_model(default_model_path())
    with pytest.raises(ModelError, match="not a personal profile"):
        load_profile(default_model_path())
    old = msgspec.json.decode(msgspec.json.encode(msgspec.structs.replace(base, sensor="leap")))
    old["version"] = 4                                      # a profile of v4.1's net: calibrate again
    (tmp_path / "old.json").write_bytes(msgspec.json.encode(old))
    with pytest.raises(ModelError, match="swipe profile .*old.json: version 4 .*'gesturebot calibrate swipes'"):
        load_profile(tmp_path / "old.json")
    personal = msgspec.structs.replace(base, sensor="leap", template_weight=1.0)
    save_model(personal, tmp_path / "me.json")
    node = SwipeDetector(SwipeDetectorConfig(profile=str(tmp_path / "me.json")))
    with caplog.at_level("WARNING"):
        node.handle("hand/frame", HandFrame(stamp=0.0, seq=0, hands=[_HAND], source="sim"))
    assert node.detectors["right"].judge is node.judge and "calibrated on sensor 'leap'" in caplog.text
    node = SwipeDetector(SwipeDetectorConfig(profile=str(tmp_path / "me.json")))
    node.handle("hand/frame", HandFrame(stamp=0.0, seq=0, hands=[_HAND], source="leap"))
    assert node.detectors["right"].judge is node.profile_judge


def _min_jerk(n):
    s = np.linspace(0, 1, n)
    return s ** 3 * (10 - 15 * s + 6 * s * s)


def _one_finger_swipe(rng, tip_move=(-0.12, 0.0, 0.0), palm_share=0.1, fps=60.0):
    """(T, 2, 3): the hand held, a 0.35 s stroke made mostly with the index (the palm follows by
    ``palm_share``), held again."""
    m = np.concatenate([np.zeros(40), _min_jerk(int(0.35 * fps)), np.ones(60)])[:, None]
    palm = np.array([0.0, 0.2, 0.0]) + palm_share * m * np.asarray(tip_move)
    tip = palm + np.array([0.0, 0.0, -0.09]) + (1 - palm_share) * m * np.asarray(tip_move)
    return np.stack([palm, tip], 1) + rng.normal(0, 0.0003, (len(m), 2, 3))


def test_a_swipe_made_with_one_finger_is_a_candidate_of_the_tip_track():
    from pipelines.training.dynamic import extraction_model
    from services.swipe_detector.strokes import TRACK_FEATURES
    from_tip = CONTEXT_FEATURES.index("from_tip")
    along = CONTEXT_FEATURES.index("other_along")
    rng = np.random.default_rng(2)
    traj = _one_finger_swipe(rng)
    node = swipe_node(extraction_model(), record_candidates=True)
    replay(node, traj, 60.0)
    tip_strokes = [c for c in node.candidates if c.features[from_tip] == 1.0]
    assert [c.label for c in tip_strokes] == ["swipe_left"]
    assert 0.05 < tip_strokes[0].features[along] < 0.2        # the palm moved a tenth of the tip's way
    assert not any(c.features[from_tip] == 0.0 and c.label == "swipe_left" for c in node.candidates)
    assert len(TRACK_FEATURES) == 4
    node = swipe_node(extraction_model(), record_candidates=True)
    replay(node, traj[:, 0], 60.0)                            # the palm alone: 1.2 cm, no stroke to judge
    assert node.candidates == []


def test_a_tip_moving_with_the_palm_is_not_followed_and_a_swipe_fires_once():
    from_tip = CONTEXT_FEATURES.index("from_tip")
    rng = np.random.default_rng(4)
    palm = demo_trajectory("swipe_right", rng, Style.sample(rng), fps=60.0)[1]
    rigid = np.stack([palm, palm + np.array([0.0, 0.0, -0.09])], 1)
    node = swipe_node(record_candidates=True)
    fired = [g.label for g in replay(node, rigid, 60.0) if g.label != "none"]
    assert fired == ["swipe_right"] and all(c.features[from_tip] == 0.0 for c in node.candidates)
    flexing = rigid.copy()                                     # the finger flexes 1.5 cm as the hand swipes
    flexing[:, 1, 1] -= 0.015 * np.sin(np.linspace(0, np.pi, len(palm)))
    node = swipe_node(record_candidates=True)
    fired = [g.label for g in replay(node, flexing, 60.0) if g.label != "none"]
    assert {c.features[from_tip] for c in node.candidates} == {0.0, 1.0}   # both points judged ...
    assert fired == ["swipe_right"]                                          # ... one swipe fired


def test_personal_templates_move_the_judgement():
    from services.swipe_detector.strokes import Judge, Template
    base = load_model(default_model_path())
    rng = np.random.default_rng(6)
    node = swipe_node(record_candidates=True)
    replay(node, demo_trajectory("swipe_up", rng, Style.sample(rng), fps=60.0)[1], 60.0)
    c = next(c for c in node.candidates if c.label == "swipe_up")
    far = np.asarray(c.features) + 5.0 * np.asarray(base.trees.sd)
    plain = Judge(base.trees)("swipe_up", c.features)
    as_swipe = Judge(base.trees, [Template("swipe_up", True, list(c.features)), Template("shake", False, list(far))], 2.0)
    as_other = Judge(base.trees, [Template("swipe_up", True, list(far)), Template("shake", False, list(c.features))], 2.0)
    assert as_swipe("swipe_up", c.features) > plain > as_other("swipe_up", c.features)
    assert abs(Judge(base.trees, [Template("swipe_up", True, list(c.features))], 0.0)("swipe_up", c.features) - plain) < 1e-12
    # a class never demonstrated counts against the candidate
    assert as_swipe("swipe_down", c.features) < Judge(base.trees)("swipe_down", c.features)


def test_trajectory_files_keep_the_tip(tmp_path):
    from pipelines.evaluation.datasets import read_trajectories, write_trajectories
    from pipelines.training.dynamic import extraction_model
    rng = np.random.default_rng(1)
    both = [rng.normal(size=(n, 2, 3)) for n in (5, 9)]
    trajs, labels, fps = read_trajectories(write_trajectories(tmp_path / "t.npz", both, ["a", "b"], 30.0))
    assert fps == 30.0 and labels == ["a", "b"] and all(np.array_equal(a, b) for a, b in zip(trajs, both))
    palm = [b[:, 0] for b in both]
    trajs, _, _ = read_trajectories(write_trajectories(tmp_path / "p.npz", palm, ["a", "b"], 30.0))
    assert all(np.array_equal(a, b) for a, b in zip(trajs, palm))
    with pytest.raises(ValueError, match=r"\(T, 3\) palm or \(T, 2, 3\)"):
        replay(swipe_node(extraction_model()), rng.normal(size=(5, 4)), 30.0)


def test_live_calibration_prompts_one_take_at_a_time():
    # the takes of `gesturebot calibrate swipes --live`, fed the simulated person's frames
    from pipelines.training.demonstrations import OTHER, DemoTakes, prompts
    from services.hand_source.node import HandSource, HandSourceConfig
    labels = prompts(1, 1)
    assert labels == ["swipe_up", "swipe_down", "swipe_left", "swipe_right", OTHER]
    src = HandSource(HandSourceConfig(script="swipe left; swipe right", loop=True, rate_hz=60, drop_rate=0.0,
                                      start_delay_s=0.0))
    takes, prompted, t = DemoTakes(labels, take_s=1.5, pause_s=0.5), [], 0.0
    while not takes.done and t < 30.0:
        for _, frame in src.tick(t):
            prompt = takes.feed(frame)
            if prompt:
                assert prompt.stamp == frame.stamp                         # in frame time
                prompted.append(prompt)
        t += 0.02
    # each take is prompted when it starts and when it ends (relax until the next; after the last: wait)
    assert [p.phase for p in prompted] == ["show", "relax"] * 5
    assert [(p.take, p.takes, p.label) for p in prompted[::2]] == [(i + 1, 5, lab) for i, lab in enumerate(labels)]
    shown = [(p.stamp, p.text) for p in prompted if p.phase == "show"]
    assert takes.done and [p.split("]")[0] for _, p in shown] == ["[1/5", "[2/5", "[3/5", "[4/5", "[5/5"]
    assert "swipe UP (1 of 1)" in shown[0][1] and "NOT a swipe" in shown[4][1]
    assert "next: swipe DOWN" in prompted[1].text and "making the profile" in prompted[-1].text
    gaps = np.diff([s for s, _ in shown])
    assert np.all(gaps >= 2.0 - 0.05) and np.all(gaps < 2.0 + 0.1)        # take 1.5 s + pause 0.5 s
    took = np.array([r.stamp - p.stamp for p, r in zip(prompted[::2], prompted[1::2])])
    assert np.all(took >= 1.5) and np.all(took < 1.5 + 0.05)
    assert takes.source == "operator" and takes.feed(frame) is None       # done: nothing more is taken
    recs = takes.recordings()
    assert [r.label for r in recs] == labels and all(r.pos.shape[1:] == (2, 3) for r in recs)
    mixed = DemoTakes(labels)
    mixed.feed(frame)
    with pytest.raises(ValueError, match="one profile is for one sensor"):
        mixed.feed(msgspec.structs.replace(frame, source="leap"))


@pytest.mark.timeout(180)
def test_live_calibration_publishes_its_prompts_for_the_viewer(tmp_path, bus_config):
    # `gesturebot calibrate swipes --live operator` as a person runs it beside an open viewer: every
    # line it prompts with reaches a subscriber over Zenoh, in order, in frame time, then the profile
    import os
    import subprocess
    import sys
    import threading
    from pathlib import Path

    from runtime.bus import Bus
    from runtime.codec import decode
    from schemas import CalibrationPrompt
    from tests.waits import wait_for

    root = Path(__file__).resolve().parent.parent
    out, got, lock = tmp_path / "me.json", [], threading.Lock()

    def heard(_topic, payload):
        with lock:
            got.append(decode(payload, CalibrationPrompt))

    env = dict(os.environ, GB_NAMESPACE=bus_config.namespace, GB_PORT=str(bus_config.port), PYTHONPATH=str(root))
    with Bus(bus_config) as bus:
        bus.subscribe_topic("calibration/prompt", heard)
        r = subprocess.run([sys.executable, "-m", "pipelines.cli", "calibrate", "swipes", "--live", "operator",
                            "--source-set", "script=swipe left; swipe right", "--source-set", "loop=true",
                            "--k", "1", "--others", "1", "--take-s", "0.8", "--out", str(out)],
                           cwd=root, env=env, capture_output=True, text=True, timeout=150)
        assert r.returncode == 0, r.stderr[-3000:]
        assert wait_for(lambda: got and got[-1].phase == "done", 10), [p.text for p in got]
    printed = r.stdout.splitlines()[1:]                    # after the line that says what is coming
    assert [p.text for p in got] == printed                # the terminal's lines, every one, in order
    assert [p.phase for p in got] == ["show", "relax"] * 5 + ["done"]
    assert [p.label for p in got[:-1:2]] == ["swipe_up", "swipe_down", "swipe_left", "swipe_right", "other"]
    assert [p.take for p in got[:-1]] == [1, 1, 2, 2, 3, 3, 4, 4, 5, 5] and {p.takes for p in got} == {5}
    stamps = [p.stamp for p in got]
    assert stamps == sorted(stamps) and stamps[-1] - stamps[0] > 5 * 0.8 + 4 * 1.0 - 0.1   # takes and pauses
    assert got[-1].profile == str(out) and out.exists() and got[-1].text.startswith(f"wrote {out}")


def test_a_live_calibration_that_fails_says_why_on_the_bus_too(capsys):
    # the viewer must not keep showing "swipe LEFT" after the command gave up
    from pipelines.commands.calibrate import Prompter
    from runtime.codec import decode
    from schemas import CalibrationPrompt
    from schemas.examples import SAMPLES

    class Bus:
        def __init__(self):
            self.sent = []

        def put(self, topic, payload):
            self.sent.append((topic, decode(payload, CalibrationPrompt)))

    bus = Bus()
    prompter = Prompter("swipes", bus)
    prompter.show(SAMPLES["calibration/prompt"])                      # take 3 of 11 starts
    assert prompter.fail("the hand source stopped after 2 of 11 takes", 2) == 2
    (_, shown), (topic, failed) = bus.sent
    assert shown == SAMPLES["calibration/prompt"] and topic == "calibration/prompt"
    assert (failed.phase, failed.take, failed.takes, failed.profile) == ("failed", 3, 11, "")
    assert failed.text == "the hand source stopped after 2 of 11 takes" and failed.stamp > 1e9   # the frames' clock
    out = capsys.readouterr()
    assert out.out == SAMPLES["calibration/prompt"].text + "\n"
    assert out.err == "gesturebot calibrate swipes: the hand source stopped after 2 of 11 takes\n"


def test_history_keeps_the_recent_samples_in_order():
    from services.swipe_detector.strokes import History
    h = History(keep_s=1.0, capacity=16)
    for i in range(500):                                   # 120 Hz for 4 s: the buffer compacts and grows
        h.push(i / 120, (i, 0, 0, 0, 0, i))
        h.push(i / 120 - 0.001, (-1,) * 6)                 # out of order: dropped
    t, p = h.since(h.last - 1.0)
    assert len(t) == 121 and np.all(np.diff(t) > 0) and p[-1, 0] == 499 and p[0, 0] == 379
    assert len(h.t) <= 512


def test_two_hands_decide_on_different_frames():
    # latency: after the frame where they appear, no frame carries both hands' decisions
    from schemas.hand import HandFrame
    from pipelines.evaluation.dynamic import _HAND
    node = swipe_node()
    left = msgspec.structs.replace(_HAND, side="left")
    both, per_hand = [], {"left": 0, "right": 0}
    for i in range(240):                                    # 2 s at 120 Hz
        out = node.handle("hand/frame", HandFrame(stamp=0.013 + i / 120, seq=i, hands=[_HAND, left]))
        both.append(len(out) == 2)
        for _, m in out:
            per_hand[m.side] += 1
    assert both[0] and not any(both[1:])
    assert 19 <= per_hand["left"] <= 21 and 19 <= per_hand["right"] <= 21    # 10 Hz each


def test_the_first_judged_stroke_compiles_nothing():
    # compile_kernels loads every signature the detector calls: a person's first swipe is judged
    # in its usual time, not after numba loads a kernel for a new array layout (about 20 ms)
    from services.swipe_detector import dtw, strokes, trees
    from services.hand_source.node import HandSource, HandSourceConfig
    SwipeDetector()                                         # compiles the kernels, once per process
    kernels = [getattr(strokes, n) for n in dir(strokes) if hasattr(getattr(strokes, n), "signatures")]
    kernels += [dtw.dtw_distance, trees.walk]
    ready = {k: list(k.signatures) for k in kernels}
    src = HandSource(HandSourceConfig(script="swipe left; wait 1", drop_rate=0.0, rate_hz=120))
    node = SwipeDetector(SwipeDetectorConfig(record_candidates=True))
    t = 0.0
    while t < 5.0:
        for _, f in src.tick(t):
            node.handle("hand/frame", f)
        t += 0.01
    assert node.candidates                                  # strokes were judged
    assert {k.__name__: list(k.signatures) for k in kernels} == {k.__name__: ready[k] for k in kernels}



def test_a_decision_is_split_over_two_frames():
    # latency: the frame that cuts the path into strokes never also judges them; the next frame of
    # that hand carries the decision, so one DynamicGesture per decision still
    from services.hand_source.node import HandSource, HandSourceConfig
    src = HandSource(HandSourceConfig(script="swipe right; wait 1", drop_rate=0.0, rate_hz=120))
    node = SwipeDetector(SwipeDetectorConfig(record_candidates=True))
    by_frame, t = [], 0.0
    while t < 6.0:
        for _, f in src.tick(t):
            by_frame.append((f.stamp, [m for _, m in node.handle("hand/frame", f)]))
        t += 0.01
    fired = [(i, m) for i, (_, ms) in enumerate(by_frame) for m in ms if m.label == "swipe_right"]
    assert len(fired) == 1
    i, msg = fired[0]
    judged_at = next(c.judged_at for c in node.candidates if c.label == "swipe_right" and c.probability >= 0.5)
    assert by_frame[i - 1][0] == judged_at and by_frame[i - 1][1] == []     # queued on the frame before, nothing sent
    assert msg.stamp == by_frame[i][0] > judged_at


def test_a_queued_decision_skips_what_the_strokes_before_it_covered():
    # A track's stroke ending within 0.1 s of the last one judged is the same motion seen again and
    # is not judged; inside one decision too, so the queue keeps its own running mark. Measured: a
    # queue without it changed the candidates of 309 of the 11,096 learning recordings (here a
    # generated shake's 1.17-1.30 s and 1.30-1.40 s strokes were both judged).
    from pipelines.training.dynamic import candidate_rows, generated_recordings
    tip = CONTEXT_FEATURES.index("from_tip")
    for rec in generated_recordings(0, 2, 2):
        rows = candidate_rows(rec)
        for track in (False, True):
            ends = [t1 for (_, t1), f in zip(rows.spans, rows.features) if (f[tip] > 0.5) == track]
            assert all(b > a + 0.1 for a, b in zip(ends, ends[1:])), (rec.label, rows.spans)
