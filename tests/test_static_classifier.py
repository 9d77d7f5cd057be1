"""Static gestures: invariant features, the shipped models on held-out simulated users, the node,
and the real SFINGE3D recordings."""
import subprocess
import sys
import json

import numpy as np
import pytest

from pipelines.training.static import CLASSES, generated_features
from services.hand_source import hand_model as hm
from services.static_classifier import features as F
from services.static_classifier.model import StaticModel, default_model_path
from services.static_classifier.node import StaticClassifier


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
    W = F.wrap_leap57(X)
    assert np.abs(W[:, :42]).max() <= np.pi + 1e-9


@pytest.mark.parametrize("layout", ["native", "leap57"])
def test_shipped_model_on_heldout_users(layout):
    model = StaticModel.load(default_model_path(layout))
    X, y = generated_features(layout, seed=12345, n_per_class=300)
    pred = model.predict(X)
    recall = [np.mean(pred[y == k] == k) for k in range(len(CLASSES))]
    assert np.mean(recall) > 0.97, dict(zip(CLASSES, np.round(recall, 3)))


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
    X, y, _ = sfinge_static(shared_data, "leap57")
    f = write_leap57(tmp_path / "sfinge.npz", X, y)
    out = subprocess.run([sys.executable, "-m", "pipelines.cli", "eval", "static", "--leap57", str(f), "--json",
                          "--plot", str(tmp_path / "c.png")], capture_output=True, text=True, check=True)
    res = json.loads(out.stdout.strip().splitlines()[-1])
    assert set(res) >= {"balanced_accuracy", "per_class_recall", "confusion"}
    # Measured 0.970 (target 0.97); 'point' is the weakest class (0.87), see docs/gestures.md.
    assert res["balanced_accuracy"] >= 0.96
