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

from pathlib import Path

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
                  use=SCORE_FEATURES, progress: bool = True, log=print, data=None, context: bool = True):
    """The shipped stroke detector. With ``context`` (default): the learned judgement
    (learn_context: generated users + the real development parts under ``data``, default
    ../shared/data) firing at CONTEXT_P_FIRE. The rule path's scorer (used when a model has no
    context net) is fitted on generated users as before, its threshold chosen on other generated
    users (the best swipe recall - fa_weight x false activations per negative demonstration; the
    fuser ignores swipes below confidence 0.5, so >= 0.5)."""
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
    if context:
        prm.meta["rules_p_fire"] = prm.p_fire
        prm.p_fire = CONTEXT_P_FIRE
        learn_context(prm, SHARED_DATA if data is None else data, seed, n_users, reps, progress=progress, log=log)
    return prm


# The context net's firing threshold: chosen by cross-validation on the development parts (folds
# by GestureMidAir user / SFINGE3D instance triple; 0.4-0.5 equally good there) and >= 0.5, the
# fuser's confidence floor.
CONTEXT_P_FIRE = 0.5
SHARED_DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data"


# ----------------------------------------------------------------------------- learned judgement
# The stroke detector's context judgement learned from data (strokes.ContextNet): every stroke the
# detector would judge (past the geometric gates) on generated demonstrations AND on the real
# DEVELOPMENT parts only (GestureMidAir users andrea, chiara, claudio, elena, elenaf; SFINGE3D
# instances 1-18; pipelines/evaluation/datasets.py), each mirrored left-right and replayed 0.8x /
# 1.25x as fast. A candidate is positive when it is the swipe of a swipe recording (its direction,
# and for generated swipes inside the swipe's own span); every other candidate (wind-ups, returns,
# strokes of drawings, shakes, grabs ...) is negative. The held-out parts and SFINGE3D's Sequences
# are never read here.

def _dummy_context(n_hidden: int = 1) -> dict:
    from services.dtw_classifier.strokes import CONTEXT_FEATURES

    n = len(CONTEXT_FEATURES)
    return dict(mu=[0.0] * n, sd=[1.0] * n, W1=[[0.0] * n_hidden] * n, b1=[0.0] * n_hidden, W2=[0.0] * n_hidden, b2=0.0)


def candidate_logs(params, recordings, progress: bool = False, desc: str = "candidates"):
    """For each recording (pos, fps, label, swipe span or None): the strokes the learned path
    judges, in order, as (features, nearest class, passes the gates, is the swipe)."""
    import copy

    from tqdm import tqdm

    from schemas.gesture import DYNAMIC_GESTURES

    prm = copy.copy(params)
    if not prm.context:
        prm.context = _dummy_context()
    out = []
    for pos, fps, label, span in tqdm(recordings, desc=desc, disable=not progress, leave=False):
        rows = []
        log = judged_strokes(prm, pos, fps)
        if span == "largest":           # the swipe is the most forceful stroke of its direction
            mine = [e for e in log if e["geo"] and e["label"] == label]
            best = max(mine, key=lambda e: e["features"][0] + e["features"][1]) if mine else None
            span = (best["t0"], best["t1"]) if best else (-1.0, -1.0)
        for e in log:
            yes = label in DYNAMIC_GESTURES and e["label"] == label and (
                span is None or (e["t0"] < span[1] and e["t1"] > span[0]))
            rows.append((e["features"], e["label"], bool(e["geo"]), bool(yes)))
        out.append(rows)
    return out


MIRROR = {"swipe_left": "swipe_right", "swipe_right": "swipe_left"}


def augment(pos: np.ndarray, fps: float, label: str, speeds=(0.8, 1.25), mirror: bool = True, tilts=(-12.0, 12.0)):
    """Variants of a real recording: as recorded, mirrored left-right (the label mirrored too),
    each of those replayed ``speeds`` times as fast and turned by ``tilts`` deg in the sensor's
    x-y plane: [(pos, fps, label)]."""
    base = [(pos, fps, label)]
    if mirror:
        base.append((pos * np.array([-1.0, 1.0, 1.0]), fps, MIRROR.get(label, label)))
    out = list(base)
    for q, _, lab in base:
        for s in speeds:
            n = max(4, int(round(len(q) / s)))
            ti = np.linspace(0, len(q) - 1, n)
            out.append((np.stack([np.interp(ti, np.arange(len(q)), q[:, j]) for j in range(3)], 1), fps, lab))
        for deg in tilts:
            a = np.radians(deg)
            R = np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])
            out.append((q @ R.T, fps, lab))
    return out


def real_dev_recordings(data):
    """The development parts only: [(pos, fps, label, source, group)] (group = GestureMidAir user,
    SFINGE3D instance number)."""
    from pipelines.evaluation.datasets import real_trajectories

    out = []
    for name in ("GestureMidAir", "SFINGE3D"):
        tr, lab, who, fps = real_trajectories(data, name, "dev")
        out += [(x, fps, l, name, str(w)) for x, l, w in zip(tr, lab, who)]
    return out


def generated_recordings(seed: int, n_users: int, reps: int, fps: float = 60.0, progress: bool = False):
    return [(pos, fps, kind, span) for pos, kind, span, _ in stroke_demos(seed, n_users, reps, fps, progress)]


OPERATOR_SWIPES = ("swipe {d}", "five; swipe {d}", "grab; swipe {d}")
OPERATOR_OTHERS = ("grab", "five; three", "point 0.55,0,0; grab", "pinch 0.05; roll 90", "thumbsup", "stop",
                   "two; four", "tap", "shake", "circle", "wave", "push")


def operator_recordings(seeds, fps: float = 120.0):
    """The simulated operator's own sentences (services/hand_source/operator.py), one episode
    each: swipes (span "largest": the swipe is the most forceful stroke of its direction; the
    operator winds up half a stroke the other way first) and other sentences (negatives)."""
    from services.hand_source.operator import Operator
    from services.hand_source.script import parse

    out = []
    scripts = [(s.format(d=d), f"swipe_{d}") for s in OPERATOR_SWIPES for d in ("left", "right", "up", "down")]
    scripts += [(s, s.split()[0]) for s in OPERATOR_OTHERS]
    for seed in seeds:
        for i, (text, label) in enumerate(scripts):
            op, t, path = Operator(parse(text), seed=seed * 100 + i), 0.0, []
            while t < 12.0 and not op.done:
                k = op.state(t)
                if k is not None:
                    path.append(k.palm)
                t += 1 / fps
            if len(path) > 10:
                out.append((np.array(path), fps, label, "largest" if label in DYNAMIC_GESTURES else None))
    return out


def outcomes(logs, probs_of, thr: float) -> list[str]:
    """The first swipe fired on each recording at threshold ``thr`` (``probs_of(i)``: the
    probabilities of recording i's candidates)."""
    from schemas.gesture import NO_GESTURE

    out = []
    for i, rows in enumerate(logs):
        p = probs_of(i)
        out.append(next((r[1] for r, q in zip(rows, p) if r[2] and q >= thr), NO_GESTURE))
    return out


def recording_scores(preds: list[str], labels: list[str]) -> tuple[float, float]:
    """(balanced accuracy over the swipe classes present, false-activation rate)."""
    from schemas.gesture import DYNAMIC_GESTURES, NO_GESTURE

    swipes = [c for c in DYNAMIC_GESTURES if c in labels]
    rec = [np.mean([p == c for p, l in zip(preds, labels) if l == c]) for c in swipes]
    neg = [p != NO_GESTURE for p, l in zip(preds, labels) if l not in DYNAMIC_GESTURES]
    return (float(np.mean(rec)) if rec else 0.0), (float(np.mean(neg)) if neg else 0.0)


def _stack(logs, weights):
    X, y, w = [], [], []
    for rows, wt in zip(logs, weights):
        for f, _, geo, yes in rows:
            if geo:
                X.append(f)
                y.append(float(yes))
                w.append(wt)
    return np.array(X), np.array(y), np.array(w)


def fit_context_net(X, y, w, n_hidden: int = 16, weight_decay: float = 1e-3, steps: int = 1500, seed: int = 0,
                    lr: float = 0.01) -> dict:
    """A one-hidden-layer tanh MLP by full-batch Adam on the weighted logistic loss (each class
    given equal total weight): the ContextNet arrays."""
    import torch

    torch.manual_seed(seed)
    mu, sd = X.mean(0), X.std(0) + 1e-6
    Xt = torch.tensor((X - mu) / sd, dtype=torch.float32)
    yt = torch.tensor(y, dtype=torch.float32)
    wt = np.asarray(w, float).copy()
    for c in (0.0, 1.0):
        m = y == c
        if m.any():
            wt[m] *= 0.5 / wt[m].sum()
    wt = torch.tensor(wt, dtype=torch.float32)
    net = torch.nn.Sequential(torch.nn.Linear(X.shape[1], n_hidden), torch.nn.Tanh(), torch.nn.Linear(n_hidden, 1))
    opt = torch.optim.Adam(net.parameters(), lr=lr, weight_decay=weight_decay)
    for _ in range(steps):
        opt.zero_grad()
        z = net(Xt).squeeze(1)
        loss = (torch.nn.functional.binary_cross_entropy_with_logits(z, yt, reduction="none") * wt).sum()
        loss.backward()
        opt.step()
    W1, b1 = net[0].weight.detach().numpy().T, net[0].bias.detach().numpy()
    W2, b2 = net[2].weight.detach().numpy()[0], float(net[2].bias.detach().numpy()[0])
    return dict(mu=mu.tolist(), sd=sd.tolist(), W1=W1.tolist(), b1=b1.tolist(), W2=W2.tolist(), b2=b2)


def net_probs(context: dict, logs):
    from services.dtw_classifier.strokes import ContextNet

    net = ContextNet(context)
    return [np.array([net(f) for f, *_ in rows]) for rows in logs]


def _compact(ctx: dict, digits: int = 5) -> dict:
    """The arrays rounded (the shipped file stays small)."""
    r = lambda v: np.round(np.asarray(v, float), digits).tolist()
    return {k: (r(v) if k != "b2" else round(float(v), digits)) for k, v in ctx.items()}


def learn_context(prm, data, seed: int = 0, n_users: int = 12, reps: int = 2, n_members: int = 3,
                  n_hidden: int = 16, weight_decay: float = 1e-3, real_weight: float = 2.0,
                  progress: bool = True, log=print) -> None:
    """Fit the ContextNet ensemble on generated users (``seed``) plus the real development parts
    under ``data`` (augmented; total weight ``real_weight`` x the generated candidates'), into
    ``prm.context``; report it on other generated users (``seed + 1``). Without ``data`` it learns
    from generated users only (and says so in ``prm.meta``)."""

    gen = generated_recordings(seed, n_users, reps, progress=progress) + operator_recordings(range(1000 + seed, 1000 + seed + n_users))
    logs = candidate_logs(prm, gen, progress, "generated candidates")
    weights = [1.0] * len(logs)
    sources = [f"generated demonstrations (services/hand_source/motion.py): {n_users} users, seed {seed}",
               f"the simulated operator's sentences (operator.py): {n_users} users, seeds from {1000 + seed}"]
    if data is not None and Path(data).is_dir():
        real = [(q, f, lab, None) for pos, fps, l, _, _ in real_dev_recordings(data) for q, f, lab in augment(pos, fps, l)]
        rlogs = candidate_logs(prm, real, progress, "real development candidates")
        ng = sum(r[2] for rows in logs for r in rows)
        nr = sum(r[2] for rows in rlogs for r in rows)
        logs += rlogs
        weights += [real_weight * ng / max(nr, 1)] * len(rlogs)
        sources.append("real DEVELOPMENT parts only (GestureMidAir andrea chiara claudio elena elenaf; SFINGE3D "
                       "instances 1-18), mirrored, at 0.8x / 1.25x speed and tilted +-12 deg")
    X, y, w = _stack(logs, weights)
    prm.context = dict(members=[_compact(fit_context_net(X, y, w, n_hidden, weight_decay, seed=seed + m))
                                for m in range(n_members)])
    held = generated_recordings(seed + 1, max(4, n_users // 2), reps, progress=progress)
    hlogs = candidate_logs(prm, held, progress, "held-out generated")
    probs = net_probs(prm.context, hlogs)
    ba, fa = recording_scores(outcomes(hlogs, lambda i: probs[i], prm.p_fire), [h[2] for h in held])
    prm.meta.update(context_sources=sources, context_candidates=int(len(y)), context_positives=int(y.sum()),
                    context_heldout_generated=dict(balanced_accuracy=ba, false_activation_rate=fa))
    log(f"context net: {n_members} x MLP({X.shape[1]}-{n_hidden}-1) on {len(y)} candidates ({int(y.sum())} swipes); "
        f"held-out generated users at p_fire {prm.p_fire:.2f}: balanced accuracy {ba:.3f}, false activations {fa:.3f}")
