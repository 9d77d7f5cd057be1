"""The swipe ceiling probe scores as the detector is scored: by subject, a swipe read as anything
else missed, every other motion read as a swipe a false activation (drawn shapes apart)."""
import numpy as np

from pipelines.evaluation.swipe_ceiling import FRAMES, features, score

NAMES = ["Grab", "Tap", "Expand", "Pinch", "RotCW", "RotCCW", "SwipeRight", "SwipeLeft", "SwipeUp", "SwipeDown",
         "SwipeX", "SwipeV", "SwipePlus", "Shake"]


def test_features_are_positions_from_the_first_palm_and_their_velocities():
    t = np.linspace(0, 1, 45)
    seq = np.zeros((45, 22, 3))
    seq[:, :, 0] = 0.3 + 0.2 * t[:, None]  # the whole hand slides 20 cm right
    seq[:, 9, 1] = 0.05                    # the index tip 5 cm above the palm
    x = features([seq], [1, 9])
    assert x.shape == (1, 12, FRAMES)
    pos, vel = x[0, :6], x[0, 6:]
    np.testing.assert_allclose(pos[0], np.linspace(0, 0.2, FRAMES), atol=1e-6)  # palm x from its start
    np.testing.assert_allclose(pos[4], 0.05, atol=1e-6)                          # tip y above the first palm
    np.testing.assert_allclose(vel[0, 1:], 10 * 0.2 / (FRAMES - 1), rtol=1e-5)   # steady, scaled velocity


def test_a_missed_swipe_and_a_firing_motion_count_by_subject():
    right, left, rot, drawn_x = (NAMES.index(n) for n in ("SwipeRight", "SwipeLeft", "RotCW", "SwipeX"))
    labels = np.array([right, right, left, rot, rot, drawn_x, right, left])
    pred = np.array([right, rot, left, left, rot, drawn_x, right, left])
    subjects = ["s1"] * 6 + ["s2"] * 2
    r = score(pred, labels, subjects, NAMES)
    assert r["all"]["recall"] == {"SwipeRight": 0.667, "SwipeLeft": 1.0}
    assert r["all"]["ba"] == round((2 / 3 + 1) / 2, 3)
    assert r["all"]["fa_other"] == 0.5 and r["all"]["fa_drawn"] == 0.0  # a drawn X read as itself fires nothing
    assert r["by_subject"]["s1"]["ba"] == 0.75 and r["by_subject"]["s2"]["ba"] == 1.0
    assert r["subject_ba_min"] == 0.75 and r["subjects_ba_ge_097"] == 1
    assert r["by_subject"]["s2"]["fa_other"] is None  # s2 showed no other motion: no figure, not a zero


def test_a_movement_runs_from_the_rest_before_its_stroke_to_the_rest_after_it():
    """Two swipes 1 s apart: each stroke's movement is its own, the rest between them cuts."""
    from pipelines.evaluation.swipe_window_probe import PAD_S, movement_span
    from pipelines.training.dynamic import Recording, candidate_rows

    t = np.arange(120) / 30.0
    x = 0.2 * (np.clip((t - 0.8) / 0.4, 0, 1) - np.clip((t - 2.4) / 0.4, 0, 1))   # right at 0.8 s, back left at 2.4 s
    palm = np.stack([x, 0 * t, 0 * t], 1)
    rec = Recording(np.stack([palm, palm + (0.0, 0.05, 0.0)], 1), 30.0, "swipe_right", "SHREC17", "s1")
    rows = candidate_rows(rec)
    assert rows.labels == ["swipe_right", "swipe_left"]
    (a0, b0), (a1, b1) = (np.array(movement_span(rec, *span)) - PAD_S for span in rows.spans)
    assert 0.5 <= a0 < 0.8 and 1.2 < b0 <= 1.6     # the first movement only, with a little rest either side
    assert 2.0 <= a1 < 2.4 and 2.8 < b1 <= 3.2
