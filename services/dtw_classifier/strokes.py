"""Swipe detection by stroke segmentation: every finished fast straight stroke of the palm, judged
once with its context by the learned ContextNet.

A swipe command is one fast, straight, roughly axis-aligned stroke of the palm, possibly preceded
by a wind-up or by the hand rising into place and followed by the hand swinging back. A drawn
shape (X, V, +, rectangle) is a chain of strokes that flow into each other at angles; a shake is a
chain of reversals. So the detector:

1. keeps the last ``history_s`` of the palm path, resampled to ``hz`` and lightly smoothed;
2. cuts it into movements (speed above ``v_rest``) and each movement into straight Strokes
   (a stroke ends where the path stops being straight; gently bending pieces merge: an arc);
3. judges each finished stroke once, ``wait_s`` after it ends, later (up to ``max_wait_s``) while
   strokes linked to it are still under way: a stroke that passes the gates (length, peak speed,
   duration, within ``max_axis_deg`` of a swipe axis in the sensor's x-y plane; Leap: x = the
   user's right, y = up) gets the ContextNet's probability over CONTEXT_FEATURES (its own shape,
   the two strokes before and after it, pauses, path, speed and displacement around it, all
   relative to its own size and speed) and fires at p >= ``p_fire``.

Every stroke past the gates is a Candidate (kept in ``judged`` when a list is given: training and
diagnostics read the same decisions the node makes).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import msgspec
import numpy as np

from schemas.domain import domain
from schemas.gesture import DYNAMIC_GESTURES, NO_GESTURE

from .dtw import dtw_distance

AXES = domain().swipe_directions
_AX_NAMES = list(AXES)
_AX = np.array([AXES[k] for k in _AX_NAMES])


class StrokeParams(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    """Segmentation, gates and timing of the stroke detector (stored in the model file)."""
    hz: float = 30.0
    history_s: float = 4.0
    smooth_s: float = 0.1
    v_rest: float = 0.07           # m/s: slower is rest
    straight_tol: float = 1.12     # a stroke's path may be this much longer than its chord
    straight_slack: float = 0.006  # m of path allowed on top (noise at slow ends)
    min_len: float = 0.05          # m: gate
    min_peak: float = 0.12         # m/s: gate
    max_duration: float = 1.6      # s: gate
    max_axis_deg: float = 40.0     # gate: in the sensor's x-y plane ...
    min_in_plane: float = 0.5      # ... with at least this fraction of the stroke in that plane (a depth
                                   # camera sees swipes that also move toward or away from it)
    sig_frac: float = 0.3          # strokes shorter than this fraction of a stroke do not hold its judgement
    sig_min: float = 0.03          # m: shorter strokes are no context at all
    windup_s: float = 0.6          # a stroke starting this soon after the previous one ends is linked to it
    wait_s: float = 0.7            # judge a stroke this long after it ends ...
    max_wait_s: float = 1.2        # ... or later while linked strokes are under way, at most this long
    bend_cos: float = 0.5          # consecutive strokes bending less than this merge into one ...
    merge_straightness: float = 0.82   # ... while the merged stroke stays this straight
    p_fire: float = 0.5

    def __post_init__(self) -> None:
        if not 5.0 <= self.hz <= 240.0 or self.history_s < self.max_wait_s + self.max_duration:
            raise ValueError("stroke params: hz must be 5..240 and history_s >= max_wait_s + max_duration")
        if not 0.0 < self.p_fire <= 1.0:
            raise ValueError("stroke params: p_fire must be in (0, 1]")


@dataclass(frozen=True, slots=True)
class Stroke:
    """One straight piece of the palm path: times (s), chord ``vec`` (m), chord length, path
    length, peak speed (m/s), sample indices into the resampled path, still under way."""
    t0: float
    t1: float
    vec: np.ndarray
    length: float
    path: float
    peak: float
    i0: int
    i1: int
    moving: bool

    @property
    def direction(self) -> np.ndarray:
        return self.vec / max(self.length, 1e-9)

    @property
    def duration(self) -> float:
        return self.t1 - self.t0


@dataclass(frozen=True, slots=True)
class Candidate:
    """A stroke past the gates, judged: its nearest swipe class, CONTEXT_FEATURES and the
    probability the ContextNet gave it."""
    t0: float
    t1: float
    label: str
    features: np.ndarray
    probability: float


@dataclass(frozen=True, slots=True)
class Decision:
    """What the node publishes for one hand: the swipe fired (or none), scores incl. none, DTW
    distance of the fired stroke to the ideal stroke, start of the stroke (or of the window)."""
    label: str
    scores: dict
    distance: float
    window_start: float


def ideal_template(direction, n: int = 20) -> np.ndarray:
    """A minimum-jerk straight stroke along ``direction``, sampled evenly in time, mean removed
    (the normalisation of dtw.normalise for a unit stroke)."""
    s = np.linspace(0.0, 1.0, n)
    m = s ** 3 * (10 - 15 * s + 6 * s * s)
    w = m[:, None] * np.asarray(direction, float)[None]
    return w - w.mean(0)


def _smooth(x: np.ndarray, k: int) -> np.ndarray:
    if k <= 1 or len(x) < k:
        return x
    pad = k // 2
    xp = np.concatenate([np.repeat(x[:1], pad, 0), x, np.repeat(x[-1:], pad, 0)])
    ker = np.ones(k) / k
    return np.stack([np.convolve(xp[:, j], ker, mode="valid")[: len(x)] for j in range(x.shape[1])], 1)


def segment(t: np.ndarray, p: np.ndarray, prm: StrokeParams) -> list[Stroke]:
    """Straight strokes of an evenly sampled, smoothed path, in time order."""
    n = len(t)
    if n < 3:
        return []
    speed = np.linalg.norm(np.gradient(p, axis=0), axis=1) * prm.hz
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    moving = speed > prm.v_rest
    strokes: list[Stroke] = []
    i = 0
    while i < n:
        if not moving[i]:
            i += 1
            continue
        b = i
        while b + 1 < n and moving[b + 1]:
            b += 1
        b_end = min(b + 1, n - 1)
        s0 = max(i - 1, 0)                 # include the sample where the movement starts
        while s0 < b_end:
            j, far, far_d = s0 + 1, s0 + 1, 0.0
            while j <= b_end:              # grow while the path stays close to its chord
                chord = float(np.linalg.norm(p[j] - p[s0]))
                if chord > far_d:
                    far, far_d = j, chord
                if cum[j] - cum[s0] > prm.straight_tol * far_d + prm.straight_slack and far_d > prm.sig_min:
                    break
                j += 1
            if j > b_end:                  # the movement ended straight: the stroke runs to its end
                e = b_end if np.linalg.norm(p[b_end] - p[s0]) >= 0.9 * far_d else far
            else:
                e = far
            e = max(e, s0 + 1)
            vec = p[e] - p[s0]
            strokes.append(Stroke(float(t[s0]), float(t[e]), vec, float(np.linalg.norm(vec)), float(cum[e] - cum[s0]),
                                  float(speed[s0:e + 1].max()), s0, e, bool(e >= n - 2 and moving[-1])))
            s0 = e
        i = b + 1
    return _merge_bends(strokes, p, cum, prm)


def _merge_bends(strokes: list[Stroke], p: np.ndarray, cum: np.ndarray, prm: StrokeParams) -> list[Stroke]:
    """Chains of gently bending strokes (an arc swept by the forearm) as one stroke."""
    out: list[Stroke] = []
    for o in strokes:
        if out:
            c = out[-1]
            vec = p[o.i1] - p[c.i0]
            length = float(np.linalg.norm(vec))
            path = float(cum[o.i1] - cum[c.i0])
            if (o.t0 - c.t1 <= 1.5 / prm.hz and float(c.direction @ o.direction) >= prm.bend_cos
                    and length >= prm.merge_straightness * path):
                out[-1] = Stroke(c.t0, o.t1, vec, length, path, max(c.peak, o.peak), c.i0, o.i1, o.moving)
                continue
        out.append(o)
    return out


def speed_dip(seg: np.ndarray) -> float:
    """The deepest valley of a stroke's speed profile relative to the lower of the peaks on either
    side (1: a single bell or a plateau, as a swipe; a drawn figure slows down at its turns)."""
    v = np.linalg.norm(np.diff(seg, axis=0), axis=1)
    if len(v) < 3:
        return 1.0
    flank = np.minimum(np.maximum.accumulate(v), np.maximum.accumulate(v[::-1])[::-1])
    return float(np.min(v / np.maximum(flank, 1e-12)))


def wiggle(seg: np.ndarray) -> float:
    """How far a stroke strays from a single smooth arc, as a fraction of its length: the RMS of
    its sideways deviation from the chord after fitting one bulge (a parabola through both ends).
    A swipe swept along an arc has none; a drawn curly bracket or a stroke with a hook has."""
    chord = seg[-1] - seg[0]
    L = float(np.linalg.norm(chord))
    if len(seg) < 4 or L < 1e-6:
        return 0.0
    d = chord / L
    rel = seg - seg[0]
    s = np.clip(rel @ d / L, 0.0, 1.0)
    r = rel - np.outer(rel @ d, d)
    b = s * (1.0 - s)
    a = (b @ r) / max(float(b @ b), 1e-12)
    return float(np.sqrt(np.mean(np.sum((r - np.outer(b, a)) ** 2, axis=1))) / L)


def nearest_axis(S: Stroke) -> tuple[str, float]:
    """(the swipe class whose axis is nearest the stroke's direction, cosine to it)."""
    cos = _AX @ S.direction
    k = int(cos.argmax())
    return _AX_NAMES[k], float(cos[k])


def passes_gates(S: Stroke, prm: StrokeParams) -> bool:
    """Long, fast and short enough, within ``max_axis_deg`` of a swipe axis in the sensor's x-y
    plane, and mostly in that plane."""
    in_plane = float(np.hypot(S.direction[0], S.direction[1]))
    return (S.length >= prm.min_len and S.peak >= prm.min_peak and S.duration <= prm.max_duration
            and in_plane >= prm.min_in_plane
            and nearest_axis(S)[1] >= in_plane * np.cos(np.radians(prm.max_axis_deg)))


def ideal_distance(S: Stroke, t: np.ndarray, p: np.ndarray, label: str) -> float:
    """DTW distance of the stroke (20 points, mean removed, divided by its extent) to the ideal
    minimum-jerk stroke of ``label``."""
    seg, ts = p[S.i0:S.i1 + 1], t[S.i0:S.i1 + 1]
    tq = np.linspace(ts[0], ts[-1], 20)
    w = np.stack([np.interp(tq, ts, seg[:, j]) for j in range(3)], 1)
    q = (w - w.mean(0)) / max(float((w.max(0) - w.min(0)).max()), 1e-6)
    return float(dtw_distance(np.ascontiguousarray(q), ideal_template(AXES[label]), 6))


# ----------------------------------------------------------------------------- context features
# Features of a candidate stroke S and what surrounds it, relative to S (its direction d, length L,
# peak speed) wherever possible, so they hold across sizes and speeds of swipe. Neighbours: the two
# nearest strokes (>= sig_min) ending before S and the two starting after it.
OWN_FEATURES = ("log_length", "log_peak", "axis_cos", "straightness", "dtw", "log_duration", "wiggle", "dip",
                "lateral", "d_y", "d_z")
NEIGHBOUR_FEATURES = ("present", "cos", "v_y", "log_len_ratio", "log_peak_ratio", "gap")
NEIGHBOURS = ("prev1", "prev2", "next1", "next2")
SURROUNDING_FEATURES = ("rest_before", "rest_after", "path_before", "path_after", "vmax_before", "vmax_after",
                        "n_before", "n_after", "dominance", "disp_before_d", "disp_before_y", "disp_before",
                        "disp_after_d", "disp_after_y", "disp_after")
CONTEXT_FEATURES = (OWN_FEATURES + tuple(f"{w}_{f}" for w in NEIGHBOURS for f in NEIGHBOUR_FEATURES)
                    + SURROUNDING_FEATURES)
BEFORE_S, AFTER_S, MAX_GAP_S, NEAR_S = 1.0, 0.7, 2.0, 1.5


def _neighbour(o: Optional[Stroke], S: Stroke, gap: float) -> tuple[float, ...]:
    """NEIGHBOUR_FEATURES of stroke ``o`` seen from S (absent: zeros and the largest gap)."""
    if o is None or gap > MAX_GAP_S:
        return (0.0, 0.0, 0.0, 0.0, 0.0, MAX_GAP_S)
    u = o.direction
    return (1.0, float(u @ S.direction), float(u[1]), float(np.log(o.length / S.length)),
            float(np.log(max(o.peak, 1e-3) / max(S.peak, 1e-3))), float(max(gap, 0.0)))


def _rest_run(rest: np.ndarray, start: int, step: int) -> int:
    """Samples at rest from ``start`` walking by ``step`` (-1 back, +1 forward)."""
    k, i = 0, start
    while 0 <= i < len(rest) and rest[i]:
        k, i = k + 1, i + step
    return k


def context_features(k: int, strokes: list[Stroke], t: np.ndarray, p: np.ndarray, speed: np.ndarray,
                     prm: StrokeParams) -> tuple[str, float, np.ndarray]:
    """(nearest swipe class, DTW distance to its ideal stroke, CONTEXT_FEATURES) of stroke k."""
    S = strokes[k]
    L, peak, d = S.length, max(S.peak, 1e-3), S.direction
    label, axis_cos = nearest_axis(S)
    seg = p[S.i0:S.i1 + 1]
    dist = ideal_distance(S, t, p, label)
    f = dict(log_length=np.log(L), log_peak=np.log(peak), axis_cos=axis_cos, straightness=L / max(S.path, 1e-9),
             dtw=dist, log_duration=np.log(max(S.duration, 1e-3)), wiggle=wiggle(seg), dip=speed_dip(seg),
             lateral=float(abs(d[0]) >= abs(d[1])), d_y=d[1], d_z=abs(d[2]))
    others = [o for o in strokes if o is not S and o.length >= prm.sig_min]
    before = sorted((o for o in others if o.t1 <= S.t0 + 1e-6), key=lambda o: -o.t1)[:2]
    after = sorted((o for o in others if o.t0 >= S.t1 - 1e-6), key=lambda o: o.t0)[:2]
    for name, side, gap_of in (("prev", before, lambda o: S.t0 - o.t1), ("next", after, lambda o: o.t0 - S.t1)):
        for i in range(2):
            o = side[i] if i < len(side) else None
            f.update(zip((f"{name}{i + 1}_{x}" for x in NEIGHBOUR_FEATURES),
                         _neighbour(o, S, gap_of(o) if o else MAX_GAP_S)))
    n = len(t)
    a, b = max(S.i0 - int(round(BEFORE_S * prm.hz)), 0), min(S.i1 + int(round(AFTER_S * prm.hz)), n - 1)
    rest = speed < prm.v_rest
    step = np.linalg.norm(np.diff(p, axis=0), axis=1)
    disp_before, disp_after = p[S.i0] - p[a], p[b] - p[S.i1]
    near = [o.length * o.peak for o in others if o.t1 >= S.t0 - NEAR_S and o.t0 <= S.t1 + NEAR_S]
    f.update(rest_before=min(_rest_run(rest, S.i0 - 1, -1) / prm.hz, 1.5),
             rest_after=min(_rest_run(rest, S.i1 + 1, 1) / prm.hz, 1.5),
             path_before=step[a:S.i0].sum() / L, path_after=step[S.i1:b].sum() / L,
             vmax_before=speed[a:S.i0].max() / peak if S.i0 > a else 0.0,
             vmax_after=speed[S.i1 + 1:b + 1].max() / peak if b > S.i1 else 0.0,
             n_before=float(sum(o.t1 >= S.t0 - NEAR_S for o in before)),
             n_after=float(sum(o.t0 <= S.t1 + AFTER_S for o in after)),
             dominance=np.log(L * peak / max(near)) if near else 3.0,
             disp_before_d=disp_before @ d / L, disp_before_y=disp_before[1] / L,
             disp_before=np.linalg.norm(disp_before) / L,
             disp_after_d=disp_after @ d / L, disp_after_y=disp_after[1] / L, disp_after=np.linalg.norm(disp_after) / L)
    return label, dist, np.array([float(f[name]) for name in CONTEXT_FEATURES])


class NetMember(msgspec.Struct, forbid_unknown_fields=True):
    """One member of the ContextNet ensemble: standardisation and a tanh hidden layer."""
    mu: list[float]
    sd: list[float]
    W1: list[list[float]]
    b1: list[float]
    W2: list[float]
    b2: float


class ContextNet:
    """The learned judgement: standardised CONTEXT_FEATURES -> tanh hidden layer -> probability
    that the stroke is a swipe command, averaged over the ensemble (an empty ensemble, a model
    not fitted yet, gives 0)."""

    def __init__(self, members: list[NetMember]) -> None:
        self.empty = not members
        if self.empty:
            return
        self.mu = np.stack([np.asarray(m.mu, float) for m in members])[:, None, :]
        self.sd = np.stack([np.asarray(m.sd, float) for m in members])[:, None, :]
        self.W1 = np.stack([np.asarray(m.W1, float) for m in members])
        self.b1 = np.stack([np.asarray(m.b1, float) for m in members])[:, None, :]
        self.W2 = np.stack([np.asarray(m.W2, float) for m in members])[:, :, None]
        self.b2 = np.array([m.b2 for m in members])[:, None, None]

    def __call__(self, f: np.ndarray) -> float:
        return float(self.batch(np.asarray(f, float)[None])[0])

    def batch(self, X: np.ndarray) -> np.ndarray:
        """Probabilities of many feature rows at once (training, cross-validation)."""
        if self.empty:
            return np.zeros(len(X))
        h = np.tanh(((np.asarray(X, float)[None] - self.mu) / self.sd) @ self.W1 + self.b1)
        z = np.clip(h @ self.W2 + self.b2, -40, 40)[..., 0]
        return np.mean(1.0 / (1.0 + np.exp(-z)), axis=0)


def push_sample(times: list, pos: list, t: float, p, keep_s: float) -> None:
    """Append a palm sample to a hand's history (out-of-order or duplicate samples are dropped)
    and forget what is older than ``keep_s``."""
    if times and t <= times[-1]:
        return
    times.append(float(t))
    pos.append(tuple(p))
    horizon = t - keep_s
    if times[0] < horizon:
        k = int(np.searchsorted(np.asarray(times), horizon))
        del times[:k], pos[:k]


class StrokeDetector:
    """Streaming swipe decisions for one hand: ``push`` palm samples, ``decide(now)``."""

    def __init__(self, params: StrokeParams, net: ContextNet, judged: Optional[list[Candidate]] = None) -> None:
        self.prm = params
        self.net = net
        self.judged = judged
        self.classes = list(DYNAMIC_GESTURES)
        self.reset()

    def reset(self) -> None:
        self.times: list[float] = []
        self.pos: list[tuple] = []
        self.judged_until = -np.inf         # strokes ending before this have been judged

    def push(self, t: float, p) -> None:
        push_sample(self.times, self.pos, t, p, self.prm.history_s + 0.2)

    def _none(self, now: float) -> Decision:
        s = {c: 0.0 for c in self.classes}
        s[NO_GESTURE] = 1.0
        return Decision(NO_GESTURE, s, float("inf"), now - 1.0)

    def _path(self, now: float) -> tuple[np.ndarray, np.ndarray] | None:
        """The last ``history_s`` resampled to ``hz`` ending at ``now`` and smoothed."""
        prm = self.prm
        if len(self.times) < 3:
            return None
        T, P = np.asarray(self.times), np.asarray(self.pos, float)
        n = int(np.floor((now - max(T[0], now - prm.history_s)) * prm.hz)) + 1
        if n < 4:
            return None
        t = now - (n - 1 - np.arange(n)) / prm.hz
        p = np.stack([np.interp(t, T, P[:, j]) for j in range(3)], 1)
        return t, _smooth(p, max(1, int(round(prm.smooth_s * prm.hz))) | 1)

    def _must_wait(self, k: int, strokes: list[Stroke], now: float) -> bool:
        """Stroke k is judged ``wait_s`` after it ends, later (up to ``max_wait_s``) while strokes
        linked to it (each starting within ``windup_s`` of the previous one's end, and not tiny
        beside it) are still under way or just ended: a return, the next stroke of a drawing."""
        prm, S = self.prm, strokes[k]
        if now >= S.t1 + prm.max_wait_s:
            return False
        if now < S.t1 + prm.wait_s:
            return True
        edge, moving = S.t1, False
        for o in strokes[k + 1:]:
            if o.t0 - edge > prm.windup_s:
                break
            if o.length >= max(prm.sig_frac * S.length, prm.sig_min) or o.moving:
                edge, moving = o.t1, o.moving
        return moving or now < edge + prm.windup_s / 2

    def decide(self, now: float) -> Decision:
        prm = self.prm
        path = self._path(now)
        if path is None:
            return self._none(now)
        t, p = path
        strokes = segment(t, p, prm)
        speed = np.linalg.norm(np.gradient(p, axis=0), axis=1) * prm.hz
        for k, S in enumerate(strokes):
            if S.t1 <= self.judged_until + 0.1 or S.moving or S.length < prm.min_len:
                continue
            if self._must_wait(k, strokes, now):
                break                                   # judge strokes in order
            self.judged_until = S.t1
            if not passes_gates(S, prm):
                continue                                # gated out: not a swipe, nothing to learn
            label, dist, f = context_features(k, strokes, t, p, speed, prm)
            prob = self.net(f)
            if self.judged is not None:
                self.judged.append(Candidate(S.t0, S.t1, label, f, prob))
            if prob >= prm.p_fire:
                scores = {c: 0.0 for c in self.classes}
                scores[label] = prob
                scores[NO_GESTURE] = 1.0 - prob
                return Decision(label, scores, dist, S.t0)
        return self._none(now)
