"""The swipe detector's boosted trees: what the fitter learned is what the node's Forest computes."""
import numpy as np

from pipelines.training.boosting import BoostParams, _tree, bin_edges, fit_trees
from services.swipe_detector.trees import NEVER, BoostedTrees, Forest


def _data(n=3000, seed=0):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, 6))
    y = ((X[:, 0] > 0.3) & (X[:, 2] < 0.5) | (X[:, 4] > 1.5)).astype(float)   # an interaction no single cut makes
    return X, y


def test_trees_learn_an_interaction_and_judge_held_out_rows():
    X, y = _data()
    trees = fit_trees(X, y, np.ones(len(y)), BoostParams(trees=60, depth=3, learning_rate=0.2))
    assert trees.check(X.shape[1]) == ""
    Xt, yt = _data(2000, seed=1)
    p = Forest(trees).batch(Xt)
    recall = [np.mean((p > 0.5)[yt == c] == c) for c in (0, 1)]
    assert min(recall) > 0.95, recall
    assert Forest(None).batch(Xt).tolist() == [0.0] * len(Xt)       # no trees: never fires


def test_the_forest_walks_the_cuts_the_fitter_made():
    # a row's leaf in the fitter (by bins) and in the Forest (by thresholds) must be the same
    X, y = _data(800)
    edges = bin_edges(X)
    Xb = np.stack([np.searchsorted(e, X[:, j], "left") for j, e in enumerate(edges)], 1).astype(np.int64)
    n_edges = np.array([len(e) for e in edges], np.int64)
    g, h = 0.5 - y, np.full(len(y), 0.25)
    feature, threshold, value, leaf = _tree(Xb, g, h, edges, n_edges, BoostParams(depth=4, min_leaf=5))
    assert (threshold < NEVER).sum() >= 4                           # it did split
    one = BoostedTrees(depth=4, base=0.0, feature=[feature.tolist()], threshold=[threshold.tolist()],
                       value=[value.tolist()], mu=[0.0] * 6, sd=[1.0] * 6)
    assert np.allclose(Forest(one).log_odds(X), value[leaf])


def test_an_unsplit_node_sends_every_row_left():
    trees = BoostedTrees(depth=1, base=0.5, feature=[[0]], threshold=[[NEVER]], value=[[1.0, -7.0]],
                         mu=[0.0], sd=[1.0])
    assert np.allclose(Forest(trees).log_odds(np.array([[1e9], [-1e9]])), 1.5)
