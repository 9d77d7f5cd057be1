"""Swipe detection by stroke segmentation: the dominant fast straight stroke and its context.

A swipe command is one fast, straight, roughly axis-aligned stroke of the palm (bell-shaped speed
profile), possibly preceded by a wind-up or by the hand rising into place, and possibly followed
by the hand swinging back. A drawn shape (rectangle, polyline, star, V) is a chain of strokes that
flow into each other at angles; a shake or wave is a chain of reversals. So instead of matching a
fixed 1 s window, the detector:

1. keeps the last ``history_s`` of the palm path, resampled to ``hz`` and lightly smoothed;
2. cuts it into movements (speed above ``v_rest``) and each movement into straight strokes
   (greedy: a stroke ends where the path stops being straight, at the point farthest from its
   start);
3. judges each finished stroke once, ``wait_s`` after it ends (longer if a reversal is under way).
   With a learned context net in the model (the default, ``StrokeParams.context``): a stroke that
   passes the geometric gates (length, peak speed, duration, axis) fires when the ContextNet
   ensemble, over CONTEXT_FEATURES of the stroke and what surrounds it (the strokes before and
   after, pauses, path, speed, displacement), gives p >= ``p_fire`` (``_decide_learned``;
   pipelines/training/dynamic.py learn_context). Without one, the hand-written rules decide:
   long, fast and straight enough, within ``max_axis_deg`` of a swipe axis in the sensor's x-y
   plane (Leap: x = the user's right, y = up), and a plausible context: strokes that touch it
   (within ``link_s``) may only be one reversal (a wind-up before it, a return after it; of two
   opposite strokes the first is the command when it is at least ``dominance`` of the second,
   otherwise it was the wind-up), the hand rising or dropping into place before a sideways
   stroke, or, after it, strokes slower than ``slow_frac`` of its peak (drifting back); anything
   else - a corner into another direction, a second reversal - marks a drawing or a shake; and
   it must be one smooth stroke (``wiggle``, ``speed_dip``: not a drawn curve);
4. (rules path) scores a surviving stroke with a logistic model of its features (length, peak speed, axis
   alignment, straightness, DTW distance to the ideal minimum-jerk stroke), fitted on generated
   demonstrations (pipelines/training/dynamic.py), and fires it when the score is >= ``p_fire``.

``decide(now)`` returns (label fired or none, scores incl. none, DTW distance of the stroke to the
ideal template, window start): the same contract as the template matcher in dtw.py.
"""
from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from schemas.gesture import DYNAMIC_GESTURES, NO_GESTURE

from .dtw import dtw_distance, push_sample

AXES = {"swipe_left": (-1.0, 0.0, 0.0), "swipe_right": (1.0, 0.0, 0.0),
        "swipe_up": (0.0, 1.0, 0.0), "swipe_down": (0.0, -1.0, 0.0)}
_AX_NAMES = list(AXES)
_AX = np.array([AXES[k] for k in _AX_NAMES])
FEATURES = ("log_length", "log_peak", "axis_cos", "straightness", "dtw", "log_duration", "n_context", "wiggle", "dip")


@dataclass
class StrokeParams:
    hz: float = 30.0
    history_s: float = 4.0
    smooth_s: float = 0.1
    v_rest: float = 0.07          # m/s: slower is rest
    straight_tol: float = 1.12    # a stroke's path may be this much longer than its chord
    straight_slack: float = 0.006  # m of path allowed on top (noise at slow ends)
    min_len: float = 0.07         # m
    min_peak: float = 0.12        # m/s
    max_duration: float = 1.6     # s
    max_axis_deg: float = 40.0
    sig_frac: float = 0.3         # context strokes shorter than this fraction of the stroke are ignored
    sig_min: float = 0.03         # m
    link_s: float = 0.3           # strokes closer than this in time belong to one movement
    windup_s: float = 0.6         # a wind-up or return may be separated by a pause this long
    wait_s: float = 0.7          # judge a stroke this long after it ends ...
    max_wait_s: float = 1.2       # ... or later while a reversal is under way, at most this long
    anti_cos: float = -0.7        # cos of the angle between a stroke and its reversal
    return_cos: float = -0.4      # ... and a swing back and down after it
    rise_cos: float = 0.45        # a rise into place before a sideways stroke
    dominance: float = 0.7
    corner_cos: float = 0.5       # a stroke across (a corner): |cos| below this; it is linked ...
    corner_link_s: float = 0.6    # ... to a stroke it leads into across a pause this long (drawings pause at corners); it ...
    perp_frac: float = 0.18       # ... counts as context from this fraction of the stroke ...
    perp_min: float = 0.02        # ... and this length (m)
    into_place_deg: float = 25.0  # a sideways stroke after a drop: rising at most this steeply (x-y plane)
    slow_frac: float = 0.5        # strokes after the command slower than this x its peak speed: drifting back
    bend_cos: float = 0.5         # consecutive strokes bending less than this merge into one ...
    merge_straightness: float = 0.82   # ... while the merged stroke stays this straight
    max_wiggle: float = 0.045     # sideways deviation from one smooth arc, fraction of the length
    min_dip: float = 0.38         # deepest valley of the speed profile / the lower flanking peak
    p_fire: float = 0.5
    weights: list = field(default_factory=lambda: [0.0] * (len(FEATURES) + 1))
    feat_mean: list = field(default_factory=lambda: [0.0] * len(FEATURES))
    feat_std: list = field(default_factory=lambda: [1.0] * len(FEATURES))
    meta: dict = field(default_factory=dict)
    # The learned judgement (empty: the hand-written context rules above): a small MLP over
    # CONTEXT_FEATURES of a candidate stroke and its surroundings; arrays as nested lists.
    context: dict = field(default_factory=dict)

    kind = "strokes"

    def save(self, path: str | Path) -> None:
        header = dict(kind="strokes", **asdict(self))
        ideal = np.stack([ideal_template(AXES[c]) for c in _AX_NAMES]).astype(np.float32)
        np.savez_compressed(path, templates=ideal, header=np.frombuffer(json.dumps(header).encode(), dtype=np.uint8))

    @classmethod
    def from_header(cls, h: dict) -> "StrokeParams":
        h = {k: v for k, v in h.items() if k != "kind" and k in cls.__dataclass_fields__}
        return cls(**h)

    # window length the node reports as ``window_start`` when nothing is pending
    @property
    def window_s(self) -> float:
        return 1.0


def ideal_template(direction, n: int = 20) -> np.ndarray:
    """A minimum-jerk straight stroke along ``direction``, sampled evenly in time and normalised
    the way dtw.normalise does (mean removed, divided by the extent)."""
    s = np.linspace(0.0, 1.0, n)
    m = s ** 3 * (10 - 15 * s + 6 * s * s)
    w = m[:, None] * np.asarray(direction, float)[None]
    return (w - w.mean(0)) / 1.0


def _smooth(x: np.ndarray, k: int) -> np.ndarray:
    if k <= 1 or len(x) < k:
        return x
    pad = k // 2
    xp = np.concatenate([np.repeat(x[:1], pad, 0), x, np.repeat(x[-1:], pad, 0)])
    ker = np.ones(k) / k
    return np.stack([np.convolve(xp[:, j], ker, mode="valid")[: len(x)] for j in range(x.shape[1])], 1)


def segment(t: np.ndarray, p: np.ndarray, prm: StrokeParams) -> list[dict]:
    """Straight strokes of an evenly sampled, smoothed path: dicts with t0, t1 (s), vec, length,
    path, peak (m/s), i0, i1, moving (still under way at the end of the path)."""
    n = len(t)
    if n < 3:
        return []
    v = np.gradient(p, axis=0) * prm.hz
    speed = np.linalg.norm(v, axis=1)
    step = np.linalg.norm(np.diff(p, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(step)])
    moving = speed > prm.v_rest
    strokes = []
    i = 0
    while i < n:
        if not moving[i]:
            i += 1
            continue
        b = i
        while b + 1 < n and moving[b + 1]:
            b += 1
        a = max(i - 1, 0)              # include the sample where the movement starts
        b_end = min(b + 1, n - 1)
        s0 = a
        while s0 < b_end:
            j = s0 + 1
            far, far_d = j, 0.0
            while j <= b_end:
                chord = np.linalg.norm(p[j] - p[s0])
                if chord > far_d:
                    far, far_d = j, chord
                path = cum[j] - cum[s0]
                if path > prm.straight_tol * far_d + prm.straight_slack and far_d > prm.sig_min:
                    break
                j += 1
            e = far if j <= b_end else b_end
            if j > b_end:                 # the movement ended straight: the stroke runs to its end
                e = b_end if np.linalg.norm(p[b_end] - p[s0]) >= 0.9 * far_d else far
            e = max(e, s0 + 1)
            vec = p[e] - p[s0]
            strokes.append(dict(t0=float(t[s0]), t1=float(t[e]), vec=vec, length=float(np.linalg.norm(vec)),
                                path=float(cum[e] - cum[s0]), peak=float(speed[s0:e + 1].max()), i0=s0, i1=e,
                                moving=bool(e >= n - 2 and moving[-1])))
            s0 = e
        i = b + 1
    return merge(strokes, p, cum, prm)


def merge(strokes: list[dict], p: np.ndarray, cum: np.ndarray, prm: StrokeParams) -> list[dict]:
    """Chains of gently bending strokes (an arc swept by the forearm) as one stroke."""
    out: list[dict] = []
    for o in strokes:
        if out:
            c = out[-1]
            vec = p[o["i1"]] - p[c["i0"]]
            length = float(np.linalg.norm(vec))
            path = float(cum[o["i1"]] - cum[c["i0"]])
            cos = float(np.dot(c["vec"], o["vec"]) / max(c["length"] * o["length"], 1e-12))
            if (o["t0"] - c["t1"] <= 1.5 / prm.hz and cos >= prm.bend_cos
                    and length >= prm.merge_straightness * path):
                out[-1] = dict(c, t1=o["t1"], vec=vec, length=length, path=path, peak=max(c["peak"], o["peak"]),
                               i1=o["i1"], moving=o["moving"])
                continue
        out.append(o)
    return out


def stroke_features(st: dict, t: np.ndarray, p: np.ndarray, n_context: int) -> tuple[str, np.ndarray]:
    """(nearest swipe class, feature vector in FEATURES order)."""
    d = st["vec"] / max(st["length"], 1e-9)
    cos = _AX @ d
    k = int(cos.argmax())
    seg = p[st["i0"]:st["i1"] + 1]
    ts = t[st["i0"]:st["i1"] + 1]
    tq = np.linspace(ts[0], ts[-1], 20)
    w = np.stack([np.interp(tq, ts, seg[:, j]) for j in range(3)], 1)
    ext = float((w.max(0) - w.min(0)).max())
    q = (w - w.mean(0)) / max(ext, 1e-6)
    dist = float(dtw_distance(np.ascontiguousarray(q), ideal_template(_AX[k]), 6))
    f = np.array([np.log(st["length"]), np.log(max(st["peak"], 1e-3)), float(cos[k]),
                  st["length"] / max(st["path"], 1e-9), dist, np.log(max(st["t1"] - st["t0"], 1e-3)),
                  float(n_context), wiggle(seg), speed_dip(seg)])
    return _AX_NAMES[k], f


# ----------------------------------------------------------------------------- learned judgement
# Features of a candidate stroke S and what surrounds it, all relative to S (its direction d, its
# length L, its peak speed), so they hold for any size and speed of swipe. Context strokes: the two
# nearest significant strokes (>= sig_min) ending before S and the two starting after it.
_OWN = ("log_length", "log_peak", "axis_cos", "straightness", "dtw", "log_duration", "wiggle", "dip",
        "lateral", "d_y", "d_z")
_NEIGH = ("present", "cos", "v_y", "log_len_ratio", "log_peak_ratio", "gap")
_AGG = ("rest_before", "rest_after", "path_before", "path_after", "vmax_before", "vmax_after",
        "n_before", "n_after", "dominance", "disp_before_d", "disp_before_y", "disp_before",
        "disp_after_d", "disp_after_y", "disp_after")
CONTEXT_FEATURES = _OWN + tuple(f"{w}_{f}" for w in ("prev1", "prev2", "next1", "next2") for f in _NEIGH) + _AGG
BEFORE_S, AFTER_S, MAX_GAP_S = 1.0, 0.7, 2.0


def _neighbour(o: dict | None, d: np.ndarray, S: dict, gap: float) -> list[float]:
    if o is None or gap > MAX_GAP_S:
        return [0.0, 0.0, 0.0, 0.0, 0.0, MAX_GAP_S]
    u = o["vec"] / max(o["length"], 1e-9)
    return [1.0, float(u @ d), float(u[1]), float(np.log(o["length"] / S["length"])),
            float(np.log(max(o["peak"], 1e-3) / max(S["peak"], 1e-3))), float(max(gap, 0.0))]


def context_features(k: int, strokes: list[dict], t: np.ndarray, p: np.ndarray, speed: np.ndarray,
                     prm: StrokeParams) -> tuple[str, np.ndarray]:
    """(nearest swipe class, CONTEXT_FEATURES) of stroke k: its own shape, the two strokes before
    and after it (direction relative to it, rise/drop, size and speed ratios, gaps), the pauses
    and the path, speed and displacement in the second before and the 0.7 s after it."""
    S = strokes[k]
    L, peak = S["length"], max(S["peak"], 1e-3)
    d = S["vec"] / L
    label, f = stroke_features(S, t, p, 0)
    own = [f[0], f[1], f[2], f[3], f[4], f[5], f[7], f[8], float(abs(d[0]) >= abs(d[1])), float(d[1]), float(abs(d[2]))]
    sig = [o for o in strokes if o is not S and o["length"] >= prm.sig_min]
    before = sorted((o for o in sig if o["t1"] <= S["t0"] + 1e-6), key=lambda o: -o["t1"])[:2]
    after = sorted((o for o in sig if o["t0"] >= S["t1"] - 1e-6), key=lambda o: o["t0"])[:2]
    neigh = []
    for i in range(2):
        o = before[i] if i < len(before) else None
        neigh += _neighbour(o, d, S, S["t0"] - o["t1"] if o else MAX_GAP_S)
    for i in range(2):
        o = after[i] if i < len(after) else None
        neigh += _neighbour(o, d, S, o["t0"] - S["t1"] if o else MAX_GAP_S)
    i0, i1, n = S["i0"], S["i1"], len(t)
    nb, na = int(round(BEFORE_S * prm.hz)), int(round(AFTER_S * prm.hz))
    a, b = max(i0 - nb, 0), min(i1 + na, n - 1)
    rest = speed < prm.v_rest
    rb = 0
    while i0 - rb - 1 >= 0 and rest[i0 - rb - 1]:
        rb += 1
    ra = 0
    while i1 + ra + 1 < n and rest[i1 + ra + 1]:
        ra += 1
    step = np.linalg.norm(np.diff(p, axis=0), axis=1)
    db, da = p[i0] - p[a], p[b] - p[i1]
    vig = L * peak
    others = [o["length"] * o["peak"] for o in sig if o["t1"] >= S["t0"] - 1.5 and o["t0"] <= S["t1"] + 1.5]
    agg = [min(rb / prm.hz, 1.5), min(ra / prm.hz, 1.5), float(step[a:i0].sum()) / L, float(step[i1:b].sum()) / L,
           float(speed[a:i0].max()) / peak if i0 > a else 0.0, float(speed[i1 + 1:b + 1].max()) / peak if b > i1 else 0.0,
           float(sum(o["t1"] >= S["t0"] - 1.5 for o in before)), float(sum(o["t0"] <= S["t1"] + AFTER_S for o in after)),
           float(np.log(vig / max(others))) if others else 3.0,
           float(db @ d) / L, float(db[1]) / L, float(np.linalg.norm(db)) / L,
           float(da @ d) / L, float(da[1]) / L, float(np.linalg.norm(da)) / L]
    return label, np.array(own + neigh + agg, float)


class ContextNet:
    """The learned judgement: standardised CONTEXT_FEATURES -> tanh hidden layer -> probability
    that the stroke is a swipe command, averaged over the ensemble's members (weights from
    pipelines/training/dynamic.py; ``c`` is one member's arrays or {"members": [...]})."""

    def __init__(self, c: dict) -> None:
        members = c.get("members", [c])
        self.mu = np.stack([np.asarray(m["mu"], float) for m in members])[:, None, :]
        self.sd = np.stack([np.asarray(m["sd"], float) for m in members])[:, None, :]
        self.W1 = np.stack([np.asarray(m["W1"], float) for m in members])
        self.b1 = np.stack([np.asarray(m["b1"], float) for m in members])[:, None, :]
        self.W2 = np.stack([np.asarray(m["W2"], float) for m in members])[:, :, None]
        self.b2 = np.array([float(m["b2"]) for m in members])[:, None, None]

    def __call__(self, f: np.ndarray) -> float:
        h = np.tanh(((np.asarray(f, float)[None, None, :] - self.mu) / self.sd) @ self.W1 + self.b1)
        z = np.clip(h @ self.W2 + self.b2, -40, 40)
        return float(np.mean(1.0 / (1.0 + np.exp(-z))))


def speed_dip(seg: np.ndarray) -> float:
    """The deepest valley of a stroke's speed profile relative to the lower of the peaks on either
    side (1: a single bell or a plateau, as a swipe; a drawn figure slows down at its turns)."""
    v = np.linalg.norm(np.diff(seg, axis=0), axis=1)
    if len(v) < 3:
        return 1.0
    left = np.maximum.accumulate(v)
    right = np.maximum.accumulate(v[::-1])[::-1]
    flank = np.minimum(left, right)
    return float(np.min(v / np.maximum(flank, 1e-12)))


def wiggle(seg: np.ndarray) -> float:
    """How far a stroke strays from a single smooth arc, as a fraction of its length: the RMS of
    its sideways deviation from the chord after fitting one bulge (a parabola through both ends).
    A swipe swept along an arc has none; a drawn curly bracket (bulges one way at the ends, the
    other way in the middle) or a stroke with a hook has."""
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


def _vigour(st: dict) -> float:
    """How forceful a stroke is: length x peak speed (of two opposite strokes, the command)."""
    return st["length"] * st["peak"]


def _relation(o: dict, d: np.ndarray, prm: StrokeParams) -> tuple[str, float]:
    """How context stroke ``o`` relates to a stroke of direction ``d``: ('anti' | 'same' |
    'perp', cosine)."""
    c = float(np.dot(o["vec"] / o["length"], d))
    return ("anti" if c <= prm.anti_cos else "same" if c >= -prm.anti_cos else "perp"), c


def _significant(o: dict, c: float, L: float, prm: StrokeParams, before: bool) -> bool:
    """Context strokes too short to matter are ignored; a sharp corner (a stroke across, 60-120
    deg) leading into the stroke counts from a smaller size than a reversal or a bend: a stroke
    that starts from a corner is the second stroke of a drawing (the hooks of a drawn bracket are
    short), while the end of a fast swipe often curls."""
    if before and abs(c) <= prm.corner_cos:
        return o["length"] >= max(prm.perp_frac * L, prm.perp_min)
    return o["length"] >= max(prm.sig_frac * L, prm.sig_min)


def judge_context(k: int, strokes: list[dict], prm: StrokeParams) -> tuple[bool, int, str, float, bool]:
    """(plausible as a command, number of context strokes, why not, end of the chain of strokes
    linked to it, whether the chain's last stroke is still under way) for stroke k.

    Before the stroke: at most one wind-up (opposite, within ``windup_s``; of the two the more
    forceful is the command) and, before a sideways stroke, the hand rising or dropping into
    place. After it: at most one return (opposite, or back and down after a sideways stroke);
    strokes after it much slower than the command (``slow_frac`` of its peak speed) are the hand
    drifting back or settling, in any direction (a loop back to the start). Anything else linked
    to it - a corner into another direction, a reversal both before and after - is a drawing or
    a shake."""
    S = strokes[k]
    L = S["length"]
    d = S["vec"] / L
    lateral = abs(d[0]) >= abs(d[1])
    # a hand lowered into place swipes level: down then up at an angle is a V
    steep_up = d[1] > np.sin(np.radians(prm.into_place_deg)) * np.hypot(d[0], d[1])
    n_ctx = 0
    # Walk outwards from the stroke; a context stroke counts while it touches the chain.
    edge = S["t0"]
    anti_before = rise_before = 0
    for o in reversed(strokes[:k]):
        rel, c = _relation(o, d, prm)
        if not _significant(o, c, L, prm, True):
            continue
        gap = edge - o["t1"]
        if rel == "anti" and gap <= prm.windup_s and anti_before == 0 and rise_before == 0:
            if _vigour(S) < prm.dominance * _vigour(o):
                return False, n_ctx, "return of an earlier stroke", S["t1"], False
            anti_before += 1
        elif gap > (prm.link_s if not anti_before else prm.link_s / 2) and not (
                abs(c) <= prm.corner_cos and gap <= prm.corner_link_s and not anti_before):
            break                             # (what came before a wind-up and a pause is another act)
        elif (lateral and rel != "anti" and abs(o["vec"][1]) / o["length"] >= prm.rise_cos
              and (o["vec"][1] > 0 or not steep_up) and rise_before == 0 and anti_before == 0):
            rise_before += 1                  # the hand lifted or lowered into place
        elif rel == "same" and anti_before == 0 and rise_before == 0:
            pass                              # the same stroke, split by a slight bend
        else:
            return False, n_ctx, "joined to a stroke in another direction (drawing)", S["t1"], False
        n_ctx += 1
        edge = o["t0"]
    edge = S["t1"]
    moving = S["moving"]
    anti_after = 0
    for o in strokes[k + 1:]:
        rel, c = _relation(o, d, prm)
        if not _significant(o, c, L, prm, False):
            continue
        gap = o["t0"] - edge
        # after a sideways swipe the hand often swings back and down at once (an arc)
        back_down = lateral and c <= prm.return_cos and o["vec"][1] <= 0.0
        if (rel == "anti" or back_down) and gap <= prm.windup_s and anti_after == 0:
            if prm.dominance * _vigour(o) > _vigour(S):
                return False, n_ctx, "wind-up of a larger stroke", o["t1"], False
            if anti_before:
                return False, n_ctx, "reversal before and after (shake, scratch)", o["t1"], False
            anti_after += 1
        elif gap > prm.link_s:
            break
        elif anti_after == 0 and rel == "same":
            pass
        elif o["peak"] <= prm.slow_frac * S["peak"] and not anti_before:
            pass                              # drifting back, settling: not part of a figure
        else:
            return False, n_ctx, "flows into another stroke (drawing or shake)", o["t1"], False
        n_ctx += 1
        edge = o["t1"]
        moving = o["moving"]
    return True, n_ctx, "", edge, moving


class StrokeDetector:
    """Streaming swipe decisions for one hand (same interface as dtw.SwipeDetector)."""

    def __init__(self, params: StrokeParams, refractory_s: float = 0.0, **_ignored) -> None:
        self.prm = params
        self.refractory_s = refractory_s
        n = len(FEATURES)     # (a model saved with fewer features does not use the newer ones)
        self.w = np.pad(np.asarray(params.weights, float), (0, n + 1 - len(params.weights)))
        self.mu = np.pad(np.asarray(params.feat_mean, float), (0, n - len(params.feat_mean)))
        self.sd = np.pad(np.asarray(params.feat_std, float), (0, n - len(params.feat_std)), constant_values=1.0)
        self.classes = list(DYNAMIC_GESTURES)
        self.net = ContextNet(params.context) if params.context else None
        self.reset()

    def reset(self) -> None:
        self.times: list[float] = []
        self.pos: list[tuple] = []
        self.judged_until = -np.inf         # strokes ending before this have been judged
        self.last_fire = -np.inf
        self.log: list[dict] = []           # judged strokes (for training and diagnostics)
        self.keep_log = False

    def push(self, t: float, p) -> None:
        push_sample(self.times, self.pos, t, p, self.prm.history_s + 0.2)

    def probability(self, f: np.ndarray) -> float:
        z = self.w[0] + float(np.dot(self.w[1:], (f - self.mu) / self.sd))
        return float(1.0 / (1.0 + np.exp(-np.clip(z, -40, 40))))

    def _none(self) -> dict:
        s = {c: 0.0 for c in self.classes}
        s[NO_GESTURE] = 1.0
        return s

    def decide(self, now: float):
        prm = self.prm
        none = self._none()
        if len(self.times) < 3:
            return NO_GESTURE, none, float("inf"), now - prm.window_s
        T = np.asarray(self.times)
        P = np.asarray(self.pos, float)
        t0 = max(T[0], now - prm.history_s)
        n = int(np.floor((now - t0) * prm.hz)) + 1
        if n < 4:
            return NO_GESTURE, none, float("inf"), now - prm.window_s
        t = now - (n - 1 - np.arange(n)) / prm.hz
        p = np.stack([np.interp(t, T, P[:, j]) for j in range(3)], 1)
        p = _smooth(p, max(1, int(round(prm.smooth_s * prm.hz))) | 1)
        strokes = segment(t, p, prm)
        fired, scores, dist, start = NO_GESTURE, none, float("inf"), now - prm.window_s
        if self.net is not None:
            return self._decide_learned(now, t, p, strokes, none)
        for k, S in enumerate(strokes):
            if S["t1"] <= self.judged_until + 0.1 or S["moving"] or S["length"] < prm.min_len:
                continue
            # Wait: a wind-up pause, a return or the next stroke of a drawing may change the verdict.
            ok, n_ctx, why, wait, chain_moving = self._context(k, strokes, now)
            if (ok or chain_moving) and wait:
                break                                   # judge strokes in order
            self.judged_until = S["t1"]
            label, f = stroke_features(S, t, p, n_ctx)
            geo = (S["peak"] >= prm.min_peak and S["t1"] - S["t0"] <= prm.max_duration
                   and f[2] >= np.cos(np.radians(prm.max_axis_deg)))
            if geo and (f[7] > prm.max_wiggle or f[8] < prm.min_dip):
                geo, why = False, why or "not one smooth stroke (wiggles or slows down mid-way: a drawn curve)"
            prob = self.probability(f) if (ok and geo) else 0.0
            if self.keep_log:
                self.log.append(dict(t0=S["t0"], t1=S["t1"], label=label, features=f, ok=ok, geo=geo, why=why))
            if prob >= prm.p_fire and now - self.last_fire >= self.refractory_s:
                scores = {c: 0.0 for c in self.classes}
                scores[label] = prob
                scores[NO_GESTURE] = 1.0 - prob
                fired, dist, start = label, float(f[4]), S["t0"]
                self.last_fire = now
                break
        return fired, scores, dist, start

    def _context(self, k: int, strokes: list[dict], now: float) -> tuple[bool, int, str, bool, bool]:
        """(the rules' verdict, context strokes, why not, whether to wait, whether the chain of
        strokes linked to it is still under way): stroke k is judged
        ``wait_s`` after it ends, longer (up to ``max_wait_s``) while what follows is still under
        way (the chain of strokes linked to it, or a movement just starting)."""
        prm, S = self.prm, strokes[k]
        ok, n_ctx, why, chain_end, chain_moving = judge_context(k, strokes, prm)
        open_ = chain_moving or now < chain_end + prm.link_s + 0.5 / prm.hz
        # a movement just starting (too short yet to count) may be a reversal or the next stroke ...
        last = strokes[-1]
        if last is not S and last["moving"] and last["t0"] - chain_end <= prm.windup_s:
            # ... unless it is already clearly going elsewhere after a pause (the hand leaving)
            known = last["length"] >= max(prm.sig_frac * S["length"], prm.sig_min)
            c = float(np.dot(last["vec"], S["vec"])) / max(last["length"] * S["length"], 1e-12)
            open_ = open_ or not (known and c > prm.return_cos and last["t0"] - chain_end > prm.link_s)
        wait = (now < S["t1"] + prm.wait_s or open_) and now < S["t1"] + prm.max_wait_s
        return ok, n_ctx, why, wait, chain_moving

    def _decide_learned(self, now: float, t: np.ndarray, p: np.ndarray, strokes: list[dict], none: dict):
        """Each finished stroke that passes the geometric gates (length, peak speed, duration,
        axis) is judged once by the learned ContextNet on its own shape and its context."""
        prm = self.prm
        speed = np.linalg.norm(np.gradient(p, axis=0), axis=1) * prm.hz
        for k, S in enumerate(strokes):
            if S["t1"] <= self.judged_until + 0.1 or S["moving"] or S["length"] < prm.min_len:
                continue
            if self._context(k, strokes, now)[3]:
                break                                   # judge strokes in order
            self.judged_until = S["t1"]
            label, f = context_features(k, strokes, t, p, speed, prm)
            geo = (S["peak"] >= prm.min_peak and S["t1"] - S["t0"] <= prm.max_duration
                   and f[2] >= np.cos(np.radians(prm.max_axis_deg)))
            prob = self.net(f) if geo else 0.0
            if self.keep_log:
                self.log.append(dict(t0=S["t0"], t1=S["t1"], label=label, features=f, ok=True, geo=geo,
                                     why="" if geo else "gates", prob=prob))
            if prob >= prm.p_fire and now - self.last_fire >= self.refractory_s:
                scores = {c: 0.0 for c in self.classes}
                scores[label] = prob
                scores[NO_GESTURE] = 1.0 - prob
                self.last_fire = now
                return label, scores, float(f[4]), S["t0"]
        return NO_GESTURE, none, float("inf"), now - prm.window_s
