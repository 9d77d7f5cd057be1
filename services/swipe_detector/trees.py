"""Boosted decision trees: the swipe detector's learned judgement of a stroke (fitted by
pipelines/training/boosting.py).

Every tree is complete to ``depth``: node ``i``'s children are ``2i + 1`` (feature <= threshold)
and ``2i + 2``; the last ``2**depth`` nodes are leaves. A node that was not worth splitting sends
every row left (threshold NEVER), so a stroke is judged by ``depth`` steps down each tree, with
no branching on the tree's shape (compiled: ``walk``). The probability is the logistic of
``base`` plus the leaves' values.
"""
from __future__ import annotations

import msgspec
import numba
import numpy as np

NEVER = 1e30          # the threshold of a node that sends every row left (JSON has no infinity)


class BoostedTrees(msgspec.Struct, forbid_unknown_fields=True):
    depth: int
    base: float                          # the log-odds every stroke starts from
    feature: list[list[int]]             # per tree, per inner node: the feature it tests
    threshold: list[list[float]]         # ... and the value above which a row goes right
    value: list[list[float]]             # per tree, per leaf: what it adds to the log-odds
    mu: list[float] = []                 # the learning set's feature means and spreads: the scale
    sd: list[float] = []                 # personal templates are compared on (strokes.Judge)

    def check(self, n_features: int) -> str:
        """Why the arrays do not make trees over ``n_features`` features ('' when they do)."""
        inner, leaves, n = 2 ** self.depth - 1, 2 ** self.depth, len(self.feature)
        if not 1 <= self.depth <= 12 or not n or len(self.threshold) != n or len(self.value) != n:
            return "the trees' arrays do not match (depth 1-12, one threshold and value row per tree)"
        if any(len(f) != inner or len(t) != inner for f, t in zip(self.feature, self.threshold)) \
                or any(len(v) != leaves for v in self.value):
            return f"a tree of depth {self.depth} needs {inner} inner nodes and {leaves} leaves"
        if min(min(f) for f in self.feature) < 0 or max(max(f) for f in self.feature) >= n_features:
            return f"a tree tests a feature outside the {n_features} computed"
        if len(self.mu) != n_features or len(self.sd) != n_features:
            return f"the feature scale (mu, sd) does not have {n_features} values"
        return ""


class Forest:
    """BoostedTrees as arrays, judging strokes in batches (an absent model gives 0)."""

    def __init__(self, trees: BoostedTrees | None) -> None:
        self.empty = trees is None
        if self.empty:
            return
        self.depth, self.base = trees.depth, trees.base
        self.feature = np.ascontiguousarray(trees.feature, np.int64)
        self.threshold = np.ascontiguousarray(trees.threshold, np.float64)
        self.value = np.ascontiguousarray(trees.value, np.float64)
        self.mu, self.sd = np.asarray(trees.mu, float), np.asarray(trees.sd, float)

    def log_odds(self, X: np.ndarray) -> np.ndarray:
        return self.base + walk(np.ascontiguousarray(X, np.float64), self.feature, self.threshold, self.value, self.depth)

    def batch(self, X: np.ndarray) -> np.ndarray:
        """Probabilities of many feature rows at once."""
        if self.empty:
            return np.zeros(len(X))
        return 1.0 / (1.0 + np.exp(-np.clip(self.log_odds(X), -40, 40)))


@numba.njit(cache=True)
def walk(X, feature, threshold, value, depth):
    """Per row of X: the sum over trees of the leaf it reaches."""
    out = np.zeros(X.shape[0])
    first_leaf = 2 ** depth - 1
    for r in range(X.shape[0]):
        total = 0.0
        for t in range(feature.shape[0]):
            node = 0
            for _ in range(depth):
                node = 2 * node + (2 if X[r, feature[t, node]] > threshold[t, node] else 1)
            total += value[t, node - first_leaf]
        out[r] = total
    return out


def compile_walk() -> None:
    """Compile (or load from numba's cache) ``walk`` for the arrays Forest passes it."""
    walk(np.zeros((1, 1)), np.zeros((1, 1), np.int64), np.full((1, 1), NEVER), np.zeros((1, 2)), 1)
