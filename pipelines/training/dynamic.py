"""Learning the swipe models from generated demonstrations: the DTW templates (below) and the
stroke detector's scorer (end of file). DTW: learning templates from generated demonstrations (services/hand_source/motion.py: the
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


# ----------------------------------------------------------------------------- stroke detector
# The default swipe model (services/dtw_classifier/strokes.py): the stroke segmentation and the
# context rules are fixed; what is learned from generated demonstrations is the logistic score of
# a candidate stroke (its features: length, peak speed, axis alignment, straightness, DTW distance
# to the ideal minimum-jerk stroke, duration, context strokes) and the firing threshold.

def stroke_demos(seed: int, n_users: int, reps: int, fps: float = 60.0, progress: bool = False):
    """Generated demonstrations: (trajectories, labels, (swipe stroke start, end) or None, user)."""
    from tqdm import tqdm

    from services.hand_source.motion import DRAWN_MOTIONS, SWIPE_VARIANTS

    rng = np.random.default_rng(seed)
    out = []
    for u in tqdm(range(n_users), desc="demonstrations", disable=not progress, leave=False):
        style = Style.sample(rng)
        for kind in DYNAMIC_GESTURES:
            for v in SWIPE_VARIANTS:
                for _ in range(reps):
                    t, pos, s0, s1 = demo_trajectory(kind, rng, style, fps=fps, variant=v)
                    out.append((pos, kind, (s0, s1), u))
        for kind in list(NEGATIVE_MOTIONS) + list(DRAWN_MOTIONS):
            for _ in range(reps):
                t, pos, _, _ = demo_trajectory(kind, rng, style, fps=fps)
                out.append((pos, kind, None, u))
    return out


def judged_strokes(params, pos: np.ndarray, fps: float, pad_s: float = 0.5, pad_after_s: float = 1.0):
    """Every stroke the detector judges on one trajectory (padded like the evaluation), with the
    scorer switched off so that all candidates are logged: list of log dicts."""
    from services.dtw_classifier.strokes import StrokeDetector

    det = StrokeDetector(params)
    det.keep_log = True
    det.prm = _no_fire(params)
    path = np.concatenate([np.repeat(pos[:1], int(pad_s * fps), 0), pos, np.repeat(pos[-1:], int(pad_after_s * fps), 0)])
    nd = 0.1
    for i, p in enumerate(path):
        t = i / fps
        det.push(t, p)
        if t + 1e-9 >= nd:
            nd += 0.1
            det.decide(t)
    for e in det.log:
        e["t0"] -= pad_s
        e["t1"] -= pad_s
    return det.log


def _no_fire(params):
    import copy

    p = copy.copy(params)
    p.p_fire = 2.0
    return p


def candidate_set(params, demos, fps: float = 60.0):
    """(features, is the swipe, demo index) of candidates passing the rules and the gates."""
    X, y, idx = [], [], []
    for i, (pos, kind, span, _) in enumerate(demos):
        for e in judged_strokes(params, pos, fps):
            if not (e["ok"] and e["geo"]):
                continue
            pos_ok = span is not None and e["label"] == kind and e["t0"] < span[1] and e["t1"] > span[0]
            X.append(e["features"])
            y.append(1.0 if pos_ok else 0.0)
            idx.append(i)
    return np.array(X), np.array(y), np.array(idx)


def fit_logistic(X: np.ndarray, y: np.ndarray, l2: float = 1e-2, iters: int = 50):
    """(weights incl. bias, mean, std): L2-regularised logistic regression by Newton steps."""
    mu, sd = X.mean(0), X.std(0) + 1e-9
    Z = np.concatenate([np.ones((len(X), 1)), (X - mu) / sd], 1)
    w = np.zeros(Z.shape[1])
    for _ in range(iters):
        p = 1 / (1 + np.exp(-np.clip(Z @ w, -40, 40)))
        g = Z.T @ (p - y) / len(y) + l2 * np.r_[0, w[1:]]
        H = (Z * (p * (1 - p))[:, None]).T @ Z / len(y) + l2 * np.diag(np.r_[0, np.ones(len(w) - 1)])
        step = np.linalg.solve(H, g)
        w -= step
        if np.abs(step).max() < 1e-8:
            break
    return w, mu, sd


# Scale- and speed-free features only: real swipes are drawn at 0.15-1 m/s and 7-40 cm, wider than
# any generated user (GestureMidAir swipes are slow, deliberate strokes of the fingertip).
SCORE_FEATURES = ("axis_cos", "straightness", "dtw", "n_context")


def learn_strokes(seed: int = 0, n_users: int = 12, reps: int = 2, fa_weight: float = 2.0,
                  use=SCORE_FEATURES, progress: bool = True, log=print):
    """The shipped stroke detector: the scorer fitted on generated users, the firing threshold
    chosen on other generated users (the best swipe recall - fa_weight x false activations per
    negative demonstration; the fuser ignores swipes below confidence 0.5, so >= 0.5)."""
    from services.dtw_classifier.strokes import StrokeDetector, StrokeParams

    from services.dtw_classifier.strokes import FEATURES

    prm = StrokeParams()
    demos = stroke_demos(seed, n_users, reps, progress=progress)
    X, y, _ = candidate_set(prm, demos)
    cols = [FEATURES.index(f) for f in use]
    w, mu, sd = fit_logistic(X[:, cols], y)
    W, M, S = np.zeros(len(FEATURES) + 1), np.zeros(len(FEATURES)), np.ones(len(FEATURES))
    W[0] = w[0]
    W[np.array(cols) + 1], M[cols], S[cols] = w[1:], mu, sd
    prm.weights, prm.feat_mean, prm.feat_std = [float(v) for v in W], [float(v) for v in M], [float(v) for v in S]
    held = stroke_demos(seed + 1, max(4, n_users // 2), reps, progress=progress)
    Xh, yh, ih = candidate_set(prm, held)
    det = StrokeDetector(prm)
    ph = np.array([det.probability(f) for f in Xh])
    neg_demo = np.array([d[2] is None for d in held])
    n_neg = int(neg_demo.sum())
    n_pos = int((~neg_demo).sum())
    best, best_u = 0.5, -np.inf
    for thr in np.linspace(0.5, 0.95, 46):      # the best recall - fa_weight x false activations
        fa = len({int(i) for i, p in zip(ih, ph) if p >= thr and neg_demo[i]}) / max(n_neg, 1)
        rc = len({int(i) for i, p, yy in zip(ih, ph, yh) if p >= thr and yy > 0}) / max(n_pos, 1)
        if rc - fa_weight * fa > best_u + 1e-9:
            best, best_u = float(thr), rc - fa_weight * fa
    prm.p_fire = best
    fired_neg = {int(i) for i, p in zip(ih, ph) if p >= best and neg_demo[i]}
    hit = {int(i) for i, p, yy in zip(ih, ph, yh) if p >= best and yy > 0}
    prm.meta = dict(seed=seed, n_users=n_users, reps=reps, source="generated demonstrations (services/hand_source/motion.py)",
                    heldout_swipe_recall=len(hit) / max(n_pos, 1), heldout_false_activations=len(fired_neg) / max(n_neg, 1),
                    n_candidates=int(len(y)), score_features=list(use))
    log(f"stroke scorer fitted on {len(y)} candidates ({int(y.sum())} swipes); threshold {best:.2f} on held-out "
        f"generated users: swipe recall {prm.meta['heldout_swipe_recall']:.3f}, false activations "
        f"{prm.meta['heldout_false_activations']:.3f} per negative demonstration")
    return prm
