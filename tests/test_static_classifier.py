"""Static gestures: invariant features, the shipped models on held-out simulated users, the node,
and the real SFINGE3D recordings."""
import subprocess
import sys
import json

import numpy as np
import pytest

from pipelines.training.static import CLASSES, generated_features
from people import hand_model as hm
from services.static_classifier import features as F
from services.static_classifier.model import StaticModel, default_model_path
from services.static_classifier.node import StaticClassifier, StaticClassifierConfig


def test_native_features_invariant_to_pose_and_position():
    rng = np.random.default_rng(0)
    users = hm.sample_users(rng, 1).take([0, 0, 0, 0])
    P = np.repeat(hm.sample_shape(rng, "three", 1), 4, axis=0)
    sign = np.array([1.0, -1.0, 1.0, -1.0])
    a = hm.pose_hands(users, P, np.zeros((4, 3)), np.tile([0, 0, -1.0], (4, 1)), np.tile([0, -1.0, 0], (4, 1)), sign)
    d, n = hm.sample_orientations(rng, 4, uniform_fraction=1.0)
    b = hm.pose_hands(users, P, rng.normal(0, 0.2, (4, 3)), d, n, sign)
    fa = F.native(a.J, a.palm, a.wrist, a.direction, a.normal, a.sign)
    fb = F.native(b.J, b.palm, b.wrist, b.direction, b.normal, b.sign)
    assert np.allclose(fa, fb, atol=1e-9)
    assert np.allclose(fa[0], fa[1], atol=1e-9)   # left hand == mirrored right hand


def test_leap57_layout():
    rng = np.random.default_rng(1)
    hb, _ = hm.generate_static(rng, 3)
    X = F.leap57(hb.J, hb.palm, hb.wrist, hb.direction, hb.normal)
    assert X.shape == (len(hb.J), 57)
    d = np.linalg.norm(hb.J[:, 0, 4] - hb.J[:, 1, 4], axis=1) * 1000
    assert np.allclose(X[:, 42], d)                            # thumb-index tip distance, mm
    assert np.allclose(X[:, 46], np.linalg.norm(hb.J[:, 0, 4] - hb.palm, axis=1) * 1000)
    inputs = F.leap57_inputs(X)
    assert inputs.shape == (len(X), 91) and np.isfinite(inputs).all()
    with pytest.raises(ValueError, match="57 columns"):
        F.leap57_inputs(X[:, :56])


def _known_hand(tilt: float, index_flexion: float, middle_abduction: float):
    """A right hand, palm down, fingers away from the user (-z) tilted up by ``tilt``; all bones
    straight except the index proximal (flexed toward the palm) and the middle proximal (turned
    toward +x); the thumb metacarpal has zero length, as a Leap reports it."""
    fwd = np.array([0.0, np.sin(tilt), -np.cos(tilt)])
    palm_normal = np.array([0.0, -np.cos(tilt), -np.sin(tilt)])
    side = np.array([1.0, 0.0, 0.0])
    wrist = np.array([0.0, 0.2, 0.1])
    J = np.empty((1, 5, 5, 3))
    for f, x in enumerate([-0.035, -0.02, 0.0, 0.018, 0.034]):
        u = [fwd, fwd, fwd]
        if f == 1:
            u = [np.cos(index_flexion) * fwd + np.sin(index_flexion) * palm_normal] * 3
        if f == 2:
            u = [np.cos(middle_abduction) * fwd + np.sin(middle_abduction) * side] * 3
        J[0, f, 0] = wrist + x * side
        J[0, f, 1] = J[0, f, 0] + (0.0 if f == 0 else 0.065) * fwd
        for b, length in enumerate([0.04, 0.025, 0.02]):
            J[0, f, b + 2] = J[0, f, b + 1] + length * u[b]
    palm = wrist + 0.05 * fwd
    return J, palm[None], wrist[None], fwd[None], palm_normal[None]


def _angle(X, finger: int, bone: int, component: int) -> float:
    return float(X[0, 2 + 8 * finger + 2 * bone + component])


def test_leap57_signs_follow_the_toolbox():
    """Bone.direction points tip -> base, the hand direction palm -> fingers, every difference is
    previous minus current: checked on a skeleton whose angles are known."""
    tilt, flex, abduct = np.radians(20.0), np.radians(30.0), np.radians(10.0)
    X = F.leap57(*_known_hand(tilt, flex, abduct))
    assert np.allclose(np.mod(X[0, 0:2] + np.pi, 2 * np.pi) - np.pi, 0.0, atol=1e-9)   # wrist->palm along the hand
    for finger in range(1, 5):
        # bone 0 points back toward the wrist: pitch(hand) - pitch(-hand) = -2 tilt, yaw half a turn
        assert np.isclose(_angle(X, finger, 0, 0), -2 * tilt)
        assert np.isclose(abs(_angle(X, finger, 0, 1)), np.pi)
    assert np.isclose(_angle(X, 1, 1, 0), flex)            # flexed toward the palm: positive pitch
    assert np.isclose(_angle(X, 1, 1, 1), 0.0, atol=1e-9)
    assert np.isclose(_angle(X, 1, 2, 0), 0.0, atol=1e-9)  # straight after the bend
    assert np.allclose(X[0, [2 + 8 * 0 + 2, 2 + 8 * 0 + 3]], 0.0, atol=1e-9)   # zero-length thumb metacarpal
    level = F.leap57(*_known_hand(0.0, flex, abduct))
    assert np.isclose(_angle(level, 2, 1, 1), abduct)      # turned toward +x: positive yaw
    assert np.isclose(_angle(level, 2, 1, 0), 0.0, atol=1e-9)


def test_leap57_model_input_ignores_the_thumb_metacarpal_direction():
    J, palm, wrist, d, n = _known_hand(np.radians(10.0), np.radians(30.0), 0.0)
    moved = J.copy()
    moved[0, 0, 0] += np.array([0.01, -0.02, 0.015])        # a thumb metacarpal the tracker made up
    a = F.leap57_inputs(F.leap57(J, palm, wrist, d, n))
    b = F.leap57_inputs(F.leap57(moved, palm, wrist, d, n))
    assert not np.allclose(F.leap57(J, palm, wrist, d, n)[:, 2:4], F.leap57(moved, palm, wrist, d, n)[:, 2:4])
    assert np.allclose(a, b, atol=1e-9)


@pytest.mark.parametrize("layout", ["native", "leap57"])
def test_shipped_model_on_heldout_users(layout):
    model = StaticModel.load(default_model_path(layout))
    X, y = generated_features(layout, seed=12345, n_per_class=300)
    pred = model.predict(X)
    recall = [np.mean(pred[y == k] == k) for k in range(len(CLASSES))]
    assert np.mean(recall) > 0.97, dict(zip(CLASSES, np.round(recall, 3)))


def test_a_model_learnt_for_other_gestures_is_refused(tmp_path):
    """The model must know exactly the catalogue's static gestures (a gesture added to
    data/domain.yaml needs a retrained model), or the node refuses to start, naming the difference."""
    from runtime.config import ConfigError
    model = StaticModel.load(default_model_path("native"))
    model.classes = [c if c != "thumbsup" else "wave" for c in model.classes]
    model.save(tmp_path / "other.npz")
    with pytest.raises(ConfigError, match="missing: thumbsup; unknown: wave.*gesturebot train static"):
        StaticClassifier(StaticClassifierConfig(model=str(tmp_path / "other.npz")))


def test_node_every_frame_and_bad_inputs():
    from runtime.node import Dispatcher
    from services.hand_source.node import HandSource, HandSourceConfig
    src = HandSource(HandSourceConfig(script="five hold=1.5", drop_rate=0.0, gap_s=2.0))
    node = StaticClassifier()
    frames, t = [], 0.0
    while t < 6.0:
        frames += [m for _, m in src.tick(t)]
        t += 0.01
    outs = [node.handle("hand/frame", f) for f in frames]
    assert all(len(o) == 1 for o in outs)
    held = [o[0][1].hands[0].label for o in outs[len(outs) // 2:len(outs) // 2 + 30] if o[0][1].hands]
    assert held.count("five") > 25
    p = outs[len(outs) // 2][0][1].hands[0].probabilities
    assert abs(sum(p.values()) - 1) < 1e-6 and "none" in p
    empty = [o for o in outs if not o[0][1].hands]
    assert empty   # frames without hands still answered, with no hands
    d = Dispatcher(node)
    assert d.deliver("hand/frame", b"\x01\x02") == [] and d.errors == {}


def test_sfinge3d_static_target(shared_data, tmp_path):
    from pipelines.evaluation.datasets import sfinge_static, write_leap57
    X, y, instance = sfinge_static(shared_data, "leap57")
    f = write_leap57(tmp_path / "sfinge.npz", X, y, groups=instance)
    out = subprocess.run([sys.executable, "-m", "pipelines.cli", "eval", "static", "--leap57", str(f), "--json",
                          "--plot", str(tmp_path / "c.png")], capture_output=True, text=True, check=True)
    res = json.loads(out.stdout.strip().splitlines()[-1])
    assert set(res) >= {"balanced_accuracy", "per_class_recall", "confusion"}
    # Measured 0.971 (target 0.97); 'point' is the weakest class (0.85), see docs/gestures.md.
    assert res["balanced_accuracy"] >= 0.96
    assert len(res["by_group"]) == 36 and min(v["balanced_accuracy"] for v in res["by_group"].values()) > 0.8


def test_shrec17_open_hands_read_as_five(shared_data):
    """A second sensor (depth camera, 20 people): open hands, by subject. Measured 0.858 (native),
    median subject 0.89 (docs/gestures.md)."""
    from pipelines.evaluation.datasets import shrec_static
    X, y, groups = shrec_static(shared_data, "native")
    pred = StaticModel.load(default_model_path("native")).predict(X)
    by_subject = [np.mean(pred[groups == k] == y[groups == k]) for k in np.unique(groups)]
    assert len(by_subject) == 20 and np.mean(pred == y) > 0.83 and np.median(by_subject) > 0.85
