"""Learning swipe templates from generated demonstrations (services/hand_source/motion.py: the
simulated operator's own swipes and other motions, per simulated user), then calibrating the
rejection threshold and the score temperature on users that took no part in learning.

Windows are taken the way the detector sees them: every 0.1 s, the last second resampled to
20 Hz. Positive windows end 0.2..0.4 s after a swipe ends; negative windows are every window of a
non-swipe motion that passes the detector's gates (minimum extent, hand settled at the end). Templates are k-medoids (under DTW)
of the positive windows of each class and of the negative windows (``none`` templates).
"""
from __future__ import annotations

import numpy as np

from schemas.gesture import DYNAMIC_GESTURES, NO_GESTURE
from services.dtw_classifier.dtw import TemplateSet, dtw_matrix, normalise, resample
from services.hand_source.motion import NEGATIVE_MOTIONS, Style, demo_trajectory

WINDOW_S, HZ, BAND, MIN_EXTENT = 1.0, 20.0, 6, 0.06
SETTLE_FRAC = 0.35   # the hand must have (nearly) stopped at the end of the window
_GATE = TemplateSet(np.zeros((0, 20, 3)), [], 0.0, 1.0, MIN_EXTENT, settle_frac=SETTLE_FRAC)   # the detector's gates only


def demo_windows(seed: int, n_users: int, reps: int, fps: float = 60.0, progress: bool = False):
    """(windows (M, N, 3) normalised, labels, extents) of generated demonstrations."""
    from tqdm import tqdm

    rng = np.random.default_rng(seed)
    W, L, E = [], [], []
    for _ in tqdm(range(n_users), desc="demonstrations", disable=not progress, leave=False):
        style = Style.sample(rng)
        for kind in list(DYNAMIC_GESTURES) + list(NEGATIVE_MOTIONS):
            for _ in range(reps):
                t, pos, t0, t1 = demo_trajectory(kind, rng, style, fps=fps, ret=0.5)
                if kind in DYNAMIC_GESTURES:
                    ends = t1 + np.arange(0.0, 0.21, 0.1)
                else:
                    ends = np.arange(WINDOW_S, t[-1] + 1e-9, 0.1)
                for end in ends:
                    raw = resample(t, pos, end, WINDOW_S, HZ)
                    q, ext = normalise(raw)
                    if ext < MIN_EXTENT or not _GATE.settled(raw, ext):
                        continue
                    W.append(q)
                    L.append(kind if kind in DYNAMIC_GESTURES else NO_GESTURE)
                    E.append(ext)
    return np.array(W), np.array(L), np.array(E)


def k_medoids(D: np.ndarray, k: int, rng: np.random.Generator, iters: int = 20) -> np.ndarray:
    """Indices of k medoids of a distance matrix (greedy farthest-first start, then alternation)."""
    n = len(D)
    k = min(k, n)
    med = [int(np.argmin(D.sum(1)))]
    while len(med) < k:
        med.append(int(np.argmax(D[:, med].min(1))))
    med = np.array(med)
    for _ in range(iters):
        assign = D[:, med].argmin(1)
        new = med.copy()
        for c in range(k):
            members = np.flatnonzero(assign == c)
            if len(members):
                new[c] = members[np.argmin(D[np.ix_(members, members)].sum(1))]
        if np.array_equal(new, med):
            break
        med = new
    return med


def learn_templates(seed: int = 0, n_users: int = 24, reps: int = 2, per_class: int = 30, n_none: int = 60,
                    max_none_windows: int = 600, progress: bool = True, log=print) -> TemplateSet:
    rng = np.random.default_rng(seed)
    W, L, _ = demo_windows(seed, n_users, reps, progress=progress)
    templates, labels = [], []
    for c in list(DYNAMIC_GESTURES) + [NO_GESTURE]:
        idx = np.flatnonzero(L == c)
        cap = max_none_windows if c == NO_GESTURE else 400
        if len(idx) > cap:
            idx = rng.choice(idx, cap, replace=False)
        D = dtw_matrix(W[idx], W[idx], BAND)
        med = idx[k_medoids(D, n_none if c == NO_GESTURE else per_class, rng)]
        templates.append(W[med])
        labels += [c] * len(med)
    ts = TemplateSet(np.concatenate(templates), labels, threshold=1.0, temperature=0.05,
                     min_extent=MIN_EXTENT, band=BAND, window_s=WINDOW_S, hz=HZ, settle_frac=SETTLE_FRAC)
    calibrate(ts, seed + 1, progress=progress, log=log)
    ts.meta = dict(seed=seed, n_users=n_users, reps=reps, per_class=per_class, n_none=n_none,
                   source="generated demonstrations (services/hand_source/motion.py)", **ts.meta)
    return ts


def calibrate(ts: TemplateSet, seed: int, n_users: int = 10, reps: int = 2, max_fa: float = 0.005,
              progress: bool = True, log=print) -> None:
    """Threshold: the largest distance keeping the per-window false-activation rate on held-out
    negatives under ``max_fa``; temperature: the NLL-optimal softmax temperature."""
    W, L, _ = demo_windows(seed, n_users, reps, progress=progress)
    D = dtw_matrix(W, ts.templates, ts.band)
    lab = np.array(ts.labels)
    classes = ts.classes
    per_class = np.stack([D[:, lab == c].min(1) for c in classes], 1)
    none_t = D[:, ~np.isin(lab, classes)].min(1) if (~np.isin(lab, classes)).any() else np.full(len(W), np.inf)
    neg = L == NO_GESTURE
    best_swipe = per_class.min(1)
    # A negative window fires when a swipe template is closer than the threshold and the none templates.
    cand = np.quantile(best_swipe[~neg], np.linspace(0.5, 1.0, 51))
    thr = float(cand[0])
    for c in cand:
        fa = np.mean((best_swipe[neg] < np.minimum(c, none_t[neg])))
        if fa <= max_fa:
            thr = float(c)
    ts.threshold = thr
    y = np.array([classes.index(x) if x in classes else len(classes) for x in L])
    best_T, best_nll = 0.05, np.inf
    for T in np.exp(np.linspace(np.log(0.005), np.log(0.5), 50)):
        z = -np.concatenate([per_class, np.minimum(thr, none_t)[:, None]], 1) / T
        z -= z.max(1, keepdims=True)
        nll = -(z[np.arange(len(y)), y] - np.log(np.exp(z).sum(1))).mean()
        if nll < best_nll:
            best_T, best_nll = float(T), nll
    ts.temperature = best_T
    z = np.concatenate([per_class, np.minimum(thr, none_t)[:, None]], 1)
    acc_pos = float(np.mean(z[~neg].argmin(1) == y[~neg]))
    fa = float(np.mean(z[neg].argmin(1) < len(classes)))
    ts.meta.update(threshold_fa_per_window=fa, heldout_swipe_window_accuracy=acc_pos)
    log(f"templates calibrated on held-out users: threshold {thr:.3f}, temperature {best_T:.3f}, "
        f"swipe windows correct {acc_pos:.3f}, false activations per window {fa:.4f}")
