"""The swipe detector's learning curve and ceilings (pipelines/training/swipe_curve.py): which
recordings each fold's trees may learn from, how a sweep is scored and summed up."""
import numpy as np
import pytest

from pipelines.training import dynamic as D
from pipelines.training.boosting import BoostParams
from pipelines.training import swipe_curve as SC
from services.swipe_detector.strokes import CONTEXT_FEATURES, Judge


def _recs():
    recs = [D.Recording(np.zeros((3, 3)), 30.0, "swipe_left", "SHREC17", f"s{w}") for w in range(10) for _ in range(2)]
    recs += [D.Recording(np.zeros((3, 3)), 30.0, "swipe_left", "GestureMidAir", f"g{w}") for w in range(5)]
    return recs


@pytest.mark.parametrize("k", [0, 3, 8])
def test_a_fold_learns_from_exactly_k_of_its_own_training_subjects_and_every_other_source(k):
    recs = _recs()
    fold = D.fold_of(recs)
    for f in range(D.FOLDS):
        keep = SC.with_subjects(recs, fold, f, k, np.random.default_rng(k))
        learned = {r.subject for r, on in zip(recs, keep) if on and r.source == "SHREC17"}
        assert len(learned) == k
        assert not any(on and fold[i] == f for i, on in enumerate(keep)), "a held subject was learned from"
        other = [i for i, r in enumerate(recs) if r.source == "GestureMidAir" and fold[i] != f]
        assert keep[other].all()


def test_more_subjects_than_a_fold_trains_on_are_refused():
    recs = _recs()
    with pytest.raises(ValueError, match="9 SHREC17 subjects asked for, fold 0 trains on 8"):
        SC.with_subjects(recs, D.fold_of(recs), 0, 9, np.random.default_rng(0))


def _point(ba, other, drawn, pair="0.7 / 0.9"):
    return dict(thresholds=pair, balanced_accuracy=ba, false_activation_rate_other=other, false_activation_rate_drawn=drawn)


def test_the_operating_point_is_the_best_accuracy_within_both_false_activation_limits():
    points = [_point(0.95, 0.02, 0.08), _point(0.80, 0.03, 0.03), _point(0.70, 0.01, 0.01), _point(0.90, 0.05, 0.01)]
    assert SC.at_target(points, 0.03)["balanced_accuracy"] == 0.80
    assert SC.at_target(points, 0.005) is None


class _Oracle:
    """Fires the positive candidates only: the sweep must then find every swipe and nothing else."""

    def __init__(self, rows):
        self.rows = rows

    def batch(self, labels, X):
        return next(x.positive.astype(float) for x in self.rows if x.features is X)


def test_a_judge_that_fires_exactly_the_positives_scores_the_candidate_ceiling():
    n = len(CONTEXT_FEATURES)
    recs = [D.Recording(np.zeros((3, 3)), 30.0, lab, "SHREC17", "s1")
            for lab in ("swipe_left", "swipe_left", "swipe_up", "drawn_x", "tap")]
    rows = [D.Rows(np.zeros((1, n)), ["swipe_left"], np.array([True])),
            D.Rows(np.zeros((0, n))),                                       # a swipe with no candidate at all
            D.Rows(np.zeros((2, n)), ["swipe_down", "swipe_up"], np.array([False, True])),
            D.Rows(np.zeros((1, n)), ["swipe_down"], np.array([False])),
            D.Rows(np.zeros((1, n)), ["swipe_right"], np.array([False]))]
    ceiling = SC.candidate_ceiling(recs, rows)
    assert ceiling == dict(recall={"swipe_up": 1.0, "swipe_left": 0.5}, balanced_accuracy=0.75)
    points = SC.sweep(recs, rows, SC.scored(recs), lambda i: _Oracle(rows))
    assert {q["balanced_accuracy"] for q in points} == {0.75}
    assert all(q["false_activation_rate_other"] == q["false_activation_rate_drawn"] == 0 for q in points)


def test_the_report_is_summed_up_and_drawn(tmp_path):
    points = [_point(0.85, 0.04, 0.09), _point(0.73, 0.02, 0.02, "0.9 / 0.95")]
    report = dict(source="SHREC17", fa_target=0.03, learning_curve={"4": points, "16": points},
                  in_sample={"every subject learned from": points}, candidates=dict(recall={"swipe_up": 1.0}, balanced_accuracy=0.97))
    text = SC.summary(report)
    assert "16 subjects learned from" in text and "0.730 / 0.020 / 0.020 (0.9 / 0.95)" in text
    assert SC.plot(report, tmp_path / "curve.png").stat().st_size > 10_000


def test_trees_fitted_in_worker_processes_are_the_ones_fitted_here_and_learn_the_positives(monkeypatch):
    monkeypatch.setattr(D, "BOOST", BoostParams(trees=30, depth=3))
    rng = np.random.default_rng(0)
    n = len(CONTEXT_FEATURES)
    recs, rows = [], []
    for w in range(40):
        X = rng.uniform(size=(6, n))
        recs.append(D.Recording(np.zeros((3, 3)), 30.0, "swipe_left", "SHREC17", f"s{w}"))
        rows.append(D.Rows(X, ["swipe_left"] * 6, X[:, 3] > 0.5))
    masks = [np.arange(40) % 2 == 0, np.ones(40, bool)]
    here, forked = SC.fit_all(recs, rows, masks, workers=1, progress=False), SC.fit_all(recs, rows, masks, workers=2, progress=False)
    assert [t.value for t in here] == [t.value for t in forked]
    held = [i for i in range(40) if i % 2]
    p = Judge(here[0]).batch([], np.concatenate([rows[i].features for i in held]))
    assert np.mean((p > 0.5) == np.concatenate([rows[i].positive for i in held])) > 0.9


def test_the_learning_set_is_extracted_once_then_read_from_its_cache(tmp_path, monkeypatch):
    calls = []

    def extract(data, seed=0, n_augment=3, progress=True):
        calls.append((data, seed, n_augment))
        return [D.Recording(np.zeros((3, 3)), 30.0, "tap", "SHREC17", "s1")], [D.Rows(np.zeros((0, 4)))]

    monkeypatch.setattr(D, "learning_set", extract)
    cache = tmp_path / "candidates.pkl"
    first = D.cached_learning_set("DATA", str(cache), seed=4, n_augment=1)
    second = D.cached_learning_set("DATA", str(cache), seed=4, n_augment=1)
    assert calls == [("DATA", 4, 1)] and cache.is_file()
    assert second[0][0].label == first[0][0].label == "tap"
    D.cached_learning_set("DATA", None)
    assert len(calls) == 2, "without a cache every call extracts"
