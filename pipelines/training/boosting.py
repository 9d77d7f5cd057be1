"""Gradient-boosted trees for the swipe detector (services/swipe_detector/trees.py), fitted on the
weighted logistic loss: each feature cut into at most ``BINS`` quantile bins, every tree grown
level by level to ``depth`` from the gradient and hessian histograms of its nodes (Newton steps,
L2-regularised leaves, at least ``min_leaf`` candidates on each side of a split)."""
from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from services.swipe_detector.trees import NEVER, BoostedTrees

BINS = 255


@dataclass(frozen=True)
class BoostParams:
    trees: int = 300
    depth: int = 7
    learning_rate: float = 0.05
    l2: float = 1.0
    min_leaf: int = 20


def bin_edges(X: np.ndarray) -> list[np.ndarray]:
    """Per feature, the (at most BINS - 1) distinct quantiles a split may fall at."""
    q = np.linspace(0, 1, BINS + 1)[1:-1]
    return [np.unique(np.quantile(X[:, j], q)) for j in range(X.shape[1])]


@numba.njit(cache=True)
def _level_histograms(Xb, g, h, node, n_nodes, n_bins):
    """Gradient, hessian and count histograms of every node of one level."""
    F = Xb.shape[1]
    G = np.zeros((n_nodes, F, n_bins))
    H = np.zeros((n_nodes, F, n_bins))
    C = np.zeros((n_nodes, F, n_bins))
    for r in range(Xb.shape[0]):
        k = node[r]
        for f in range(F):
            b = Xb[r, f]
            G[k, f, b] += g[r]
            H[k, f, b] += h[r]
            C[k, f, b] += 1.0
    return G, H, C


@numba.njit(cache=True)
def _best_splits(G, H, C, n_edges, l2, min_leaf):
    """Per node: (feature, bin) of the best split, bin -1 when none gains."""
    n_nodes, F, _ = G.shape
    best_f = np.zeros(n_nodes, np.int64)
    best_b = -np.ones(n_nodes, np.int64)
    best_gain = np.zeros(n_nodes)
    for k in range(n_nodes):
        Gt, Ht, Ct = G[k, 0].sum(), H[k, 0].sum(), C[k, 0].sum()
        if Ct < 2 * min_leaf:
            continue
        parent = Gt * Gt / (Ht + l2)
        for f in range(F):
            gl, hl, cl = 0.0, 0.0, 0.0
            for b in range(n_edges[f]):
                gl += G[k, f, b]
                hl += H[k, f, b]
                cl += C[k, f, b]
                if cl < min_leaf:
                    continue
                if Ct - cl < min_leaf:
                    break
                gain = gl * gl / (hl + l2) + (Gt - gl) ** 2 / (Ht - hl + l2) - parent
                if gain > best_gain[k] + 1e-12:
                    best_gain[k], best_f[k], best_b[k] = gain, f, b
    return best_f, best_b


def _tree(Xb, g, h, edges, n_edges, prm: BoostParams):
    """One tree's (features, thresholds, leaf values) and each row's leaf."""
    inner = 2 ** prm.depth - 1
    feature, threshold = np.zeros(inner, np.int64), np.full(inner, NEVER)
    node = np.zeros(len(Xb), np.int64)                 # index within the current level
    for d in range(prm.depth):
        n_nodes = 2 ** d
        G, H, C = _level_histograms(Xb, g, h, node, n_nodes, BINS)
        f, b = _best_splits(G, H, C, n_edges, prm.l2, prm.min_leaf)
        for k in np.flatnonzero(b >= 0):               # this level's first node in the tree is n_nodes - 1
            feature[n_nodes - 1 + k], threshold[n_nodes - 1 + k] = f[k], edges[f[k]][b[k]]
        right = (b[node] >= 0) & (Xb[np.arange(len(Xb)), f[node]] > b[node])
        node = 2 * node + right
    leaves = 2 ** prm.depth
    G = np.bincount(node, g, leaves)
    H = np.bincount(node, h, leaves)
    value = -prm.learning_rate * G / (H + prm.l2)
    return feature, threshold, value, node


def fit_trees(X: np.ndarray, y: np.ndarray, w: np.ndarray, prm: BoostParams = BoostParams(),
              progress=None) -> BoostedTrees:
    """Boosted trees on the weighted logistic loss (each class given equal total weight, as the
    detector's candidates are mostly negative); ``progress``: called with each tree's number."""
    X, y = np.asarray(X, float), np.asarray(y, float)
    w = np.asarray(w, float).copy()
    for c in (0.0, 1.0):
        if (y == c).any():
            w[y == c] *= 0.5 / w[y == c].sum()
    w *= len(y)                                         # mean weight 1: l2 and min_leaf keep their scale
    edges = bin_edges(X)
    n_edges = np.array([len(e) for e in edges], np.int64)
    Xb = np.stack([np.searchsorted(e, X[:, j], "left") for j, e in enumerate(edges)], 1).astype(np.int64)
    base = float(np.log(max((w * y).sum(), 1e-9) / max((w * (1 - y)).sum(), 1e-9)))
    z = np.full(len(y), base)
    feats, thrs, vals = [], [], []
    for t in range(prm.trees):
        p = 1.0 / (1.0 + np.exp(-z))
        f, thr, v, leaf = _tree(Xb, w * (p - y), w * p * (1 - p), edges, n_edges, prm)
        z += v[leaf]
        feats.append(f.tolist())
        thrs.append([round(float(a), 6) for a in thr])
        vals.append(np.round(v, 6).tolist())
        if progress:
            progress(t)
    return BoostedTrees(depth=prm.depth, base=round(base, 6), feature=feats, threshold=thrs, value=vals,
                        mu=np.round(X.mean(0), 5).tolist(), sd=np.round(X.std(0) + 1e-6, 5).tolist())
