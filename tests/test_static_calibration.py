"""Personal static profiles (issue 12 part 3): fitted on one person's demonstrations, applied to
frames of their sensor only, refused at start when the file is bad."""
import json
import subprocess
import sys

import numpy as np
import pytest

from pipelines.training.static import CLASSES, generated_features
from runtime.config import ConfigError
from services.static_classifier import features as F
from services.static_classifier.model import StaticModel, default_model_path
from services.static_classifier.node import StaticClassifier, StaticClassifierConfig
from services.static_classifier.profile import PersonalTerm, fit_profile, save_profile


def _balanced(pred, y, rows):
    return np.mean([np.mean(pred[rows & (y == c)] == c) for c in np.unique(y[rows])])


def _shifted_user(fraction: float):
    """One generated user whose every shape is held a ``fraction`` of the way toward the next
    class's (a sloppy, consistent habit), and the first two frames of each class as demonstrations."""
    X, y = generated_features("native", seed=7, n_per_class=40)
    means = np.stack([X[y == c].mean(0) for c in range(len(CLASSES))])
    toward = (np.arange(len(CLASSES)) + 1) % len(CLASSES)
    demo = np.zeros(len(y), bool)
    for c in range(len(CLASSES)):
        demo[np.flatnonzero(y == c)[:2]] = True
    return X, X + fraction * (means[toward[y]] - means[y]), y, demo


def test_a_profile_improves_a_shifted_user_and_leaves_a_typical_one_alone():
    model = StaticModel.load(default_model_path("native"))
    X, shifted, y, demo = _shifted_user(0.5)
    zero = _balanced(model.predict(shifted), y, ~demo)
    term = PersonalTerm(fit_profile(shifted[demo], y[demo], model.classes, "native", "leap"), model)
    calibrated = _balanced(model.predict(shifted, term), y, ~demo)
    assert zero < 0.7 and calibrated > zero + 0.08, (zero, calibrated)   # measured 0.48 -> 0.59
    typical = PersonalTerm(fit_profile(X[demo], y[demo], model.classes, "native", "leap"), model)
    assert _balanced(model.predict(X, typical), y, ~demo) >= _balanced(model.predict(X), y, ~demo) - 0.01


def _held_five_frames():
    from services.hand_source.node import HandSource, HandSourceConfig
    src = HandSource(HandSourceConfig(script="five hold=3.0", drop_rate=0.0))
    frames, t = [], 0.0
    while t < 3.0:
        frames += [m for topic, m in src.tick(t) if topic == "hand/frame" and m.hands]
        t += 0.01
    return frames[-60:]      # the hand has settled into the pose (it moves there first)


def test_a_profile_applies_to_frames_of_its_sensor_only(tmp_path):
    """A deliberately wrong profile (this person's open hand demonstrated as 'four') changes the
    label on frames of its sensor, and leaves frames of another source to the shipped model, counted."""
    frames = _held_five_frames()
    model = StaticModel.load(default_model_path("native"))
    X = np.concatenate([model.features(*F.hand_arrays(f.hands)) for f in frames[:20]])
    source = frames[0].source
    for sensor, expect in ((source, "four"), ("some_other_sensor", "five")):
        path = save_profile(fit_profile(X, np.full(len(X), CLASSES.index("four")), model.classes, "native", sensor),
                            tmp_path / f"{sensor}.json")
        node = StaticClassifier(StaticClassifierConfig(profile=str(path)))
        labels = [node.handle("hand/frame", f)[0][1].hands[0].label for f in frames[20:60]]
        assert labels.count(expect) > 35, (sensor, labels)
        counted = node.service_status()["frames_other_sensor"]
        assert counted == ({} if sensor == source else {source: 40})


@pytest.mark.parametrize("content, reason", [
    (b"not json", "cannot read it"),
    (json.dumps({"format": "gesturebot.swipe_detector", "version": 3}).encode(), "is not 'gesturebot.static_profile'"),
    (json.dumps({"format": "gesturebot.static_profile", "version": 99}).encode(), "version 99 is not supported"),
    (json.dumps({"format": "gesturebot.static_profile", "version": 1, "sensor": "leap", "layout": "native",
                 "classes": CLASSES, "prototypes": [[0.0] * 5], "labels": [0]}).encode(), "do not fit"),
    (json.dumps({"format": "gesturebot.static_profile", "version": 1, "sensor": "leap", "layout": "leap57",
                 "classes": CLASSES, "prototypes": [[0.0] * 57], "labels": [0]}).encode(),
     "leap57 layout, it cannot adjust a native model"),
])
def test_a_bad_profile_is_refused_at_start(tmp_path, content, reason):
    path = tmp_path / "profile.json"
    path.write_bytes(content)
    with pytest.raises(ConfigError, match=f"profile {path}.*{reason}"):
        StaticClassifier(StaticClassifierConfig(profile=str(path)))


def test_calibrate_static_and_eval_with_calibration(tmp_path):
    X, shifted, y, demo = _shifted_user(0.5)
    X57, y57 = generated_features("leap57", seed=7, n_per_class=10)
    np.savez(tmp_path / "demos.npz", X=shifted[demo], y=y[demo])
    np.savez(tmp_path / "demos57.npz", X=X57, y=y57)                      # with 'none' (8) shapes
    np.savez(tmp_path / "test57.npz", X=X57[y57 < 8], y=y57[y57 < 8])     # a test file has the 8 gestures

    def cli(*args):
        return subprocess.run([sys.executable, "-m", "pipelines.cli", *args], capture_output=True, text=True)

    out = cli("calibrate", "static", "--demos", str(tmp_path / "demos.npz"), "--sensor", "leap",
              "--out", str(tmp_path / "me.json"))
    assert out.returncode == 0, out.stderr
    assert "profile=" in out.stdout and StaticClassifier(StaticClassifierConfig(profile=str(tmp_path / "me.json")))
    bad = cli("calibrate", "static", "--demos", str(tmp_path / "demos.npz"))
    assert bad.returncode == 2 and "--sensor" in bad.stderr
    res = cli("eval", "static", "--leap57", str(tmp_path / "test57.npz"), "--calibration",
              str(tmp_path / "demos57.npz"), "--json", "--plot", str(tmp_path / "c.png"))
    result = json.loads(res.stdout.strip().splitlines()[-1])
    assert result["calibration"] == str(tmp_path / "demos57.npz") and result["balanced_accuracy"] > 0.95


def test_calibration_by_subject_on_real_open_hands(shared_data):
    """SHREC'17 (depth camera, 20 subjects): two demonstrations of the open hand, scored on the
    subject's later recordings. Measured leap57 0.770 zero-shot -> 0.963 (docs/gestures.md)."""
    from pipelines.evaluation.datasets import shrec_static
    from pipelines.evaluation.static_calibration import by_person
    model = StaticModel.load(default_model_path("leap57"))
    X, y, rec = shrec_static(shared_data, "leap57", by_recording=True)
    r = by_person(model, X, y, rec // 10000, rec, ks=(2,))
    assert r["k2"]["balanced_accuracy"] > r["zero_shot"]["balanced_accuracy"] + 0.1
    assert len(r["k2"]["by_person"]) == 20


def test_live_static_takes_keep_the_held_half_of_each_prompted_take():
    # the takes of `gesturebot calibrate static --live`, fed the simulated person's frames
    from pipelines.training.static_demonstrations import StaticTakes, static_prompts
    from services.hand_source.node import HandSource, HandSourceConfig
    labels = static_prompts(1, 1)
    assert labels == list(CLASSES)
    src = HandSource(HandSourceConfig(script="five hold=30", rate_hz=60, drop_rate=0.0, start_delay_s=0.0))
    takes, prompted, t = StaticTakes(labels, take_s=1.0, pause_s=0.5), [], 0.0
    while not takes.done and t < 30.0:
        for _, frame in src.tick(t):
            prompt = takes.feed(frame)
            if prompt:
                prompted.append(prompt)
        t += 0.02
    # each take: show the shape, hold it still from its half (what counts), relax
    assert [p.phase for p in prompted] == ["show", "hold", "relax"] * 9
    assert all(p.calibrating == "static" for p in prompted)
    holds = np.array([h.stamp - p.stamp for p, h in zip(prompted[::3], prompted[1::3])])
    assert np.all(holds >= 0.5) and np.all(holds < 0.5 + 0.05) and prompted[1].seconds == 0.5
    shown = [p.text for p in prompted if p.phase == "show"]
    assert takes.done and len(shown) == 9 and "show a FIST and hold it (1 of 1)" in shown[0] and "OTHER" in shown[8]
    model = StaticModel.load(default_model_path("native"))
    X, y = takes.frames(model)
    assert X.shape[1] == F.N_NATIVE and sorted(set(y)) == list(range(9))
    per_take = np.bincount(y)
    assert np.all(per_take >= 20) and np.all(per_take <= 35)       # about the held half of 60 frames a take
