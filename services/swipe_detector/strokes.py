"""Swipe detection by stroke segmentation: every finished fast straight stroke of the palm or of the
index fingertip, judged once with its context by learned boosted trees.

A swipe command is one fast, straight, roughly axis-aligned stroke of the palm, possibly preceded
by a wind-up or by the hand rising into place and followed by the hand swinging back. A drawn
shape (X, V, +, rectangle) is a chain of strokes that flow into each other at angles; a shake is a
chain of reversals. So the detector:

1. keeps the last ``history_s`` of the palm path and of the index fingertip's, resampled to ``hz``
   and lightly smoothed; the two are the detector's two ``TRACKS`` (a swipe made with one finger
   barely moves the palm; a tip that moves rigidly with the palm adds nothing and is not followed);
2. cuts it into movements (speed above ``v_rest``) and each movement into straight Strokes
   (a stroke ends where the path stops being straight; gently bending pieces merge: an arc);
3. judges each finished stroke once, ``wait_s`` after it ends, later (up to ``max_wait_s``) while
   strokes linked to it are still under way: a stroke that passes the gates (length, peak speed,
   duration, within ``max_axis_deg`` of a swipe axis in the sensor's x-y plane; Leap: x = the
   user's right, y = up) gets the trees' probability over CONTEXT_FEATURES (its own shape,
   the two strokes before and after it, pauses, path, speed and displacement around it, all
   relative to its own size and speed, and what the other track did meanwhile: a finger that
   moves while the palm stays is a tap or a pinch, not a swipe), moved by the user's own
   demonstrated strokes under a personal profile (``Judge``), and fires at p >= ``p_fire`` (a tip
   stroke at p >= ``p_fire_tip``); a stroke that overlaps in time one that fired (its twin on the
   other track) never fires again.

Every stroke past the gates is a Candidate (kept in ``judged`` when a list is given: training and
diagnostics read the same decisions the node makes).
"""
from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Optional

import msgspec
import numba
import numpy as np

from schemas.domain import domain
from schemas.gesture import DYNAMIC_GESTURES, NO_GESTURE

from .trees import BoostedTrees, Forest, compile_walk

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
    p_fire: float = 0.7            # cross-validated by subject on segmented and continuous motion (docs/gestures.md)
    p_fire_tip: float = 0.9        # a stroke of the tip's track fires only at this (fingers move in many non-swipes)
    rigid_m: float = 0.004         # m: a tip whose offset from the palm varies less than this is not followed

    def __post_init__(self) -> None:
        if not 5.0 <= self.hz <= 240.0 or self.history_s < self.max_wait_s + self.max_duration:
            raise ValueError("stroke params: hz must be 5..240 and history_s >= max_wait_s + max_duration")
        if not (0.0 < self.p_fire <= 1.0 and 0.0 < self.p_fire_tip <= 1.0):
            raise ValueError("stroke params: p_fire and p_fire_tip must be in (0, 1]")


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
    """A stroke past the gates, judged: its nearest swipe class, CONTEXT_FEATURES, the
    probability the judge gave it and when it was judged (the decision's time)."""
    t0: float
    t1: float
    label: str
    features: np.ndarray
    probability: float
    judged_at: float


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


_IDEAL = {label: ideal_template(d) for label, d in AXES.items()}   # the same for every stroke: made once


def _smooth(x: np.ndarray, k: int) -> np.ndarray:
    if k <= 1 or len(x) < k:
        return x
    pad = k // 2
    xp = np.concatenate([np.repeat(x[:1], pad, 0), x, np.repeat(x[-1:], pad, 0)])
    return sum(xp[i:i + len(x)] for i in range(k)) / k          # a moving mean of k samples, every column at once


@numba.njit(cache=True)
def _cuts(p: np.ndarray, cum: np.ndarray, moving: np.ndarray, tol: float, slack: float, sig_min: float) -> np.ndarray:
    """(start, end) sample indices of the straight pieces of every movement (a run of moving
    samples): a piece grows while its path stays within ``tol`` x its chord (+ ``slack``)."""
    n = len(p)
    out = np.empty((n, 2), np.int64)
    m, i = 0, 0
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
                chord = np.sqrt(np.sum((p[j] - p[s0]) ** 2))
                if chord > far_d:
                    far, far_d = j, chord
                if cum[j] - cum[s0] > tol * far_d + slack and far_d > sig_min:
                    break
                j += 1
            if j > b_end:                  # the movement ended straight: the stroke runs to its end
                e = b_end if np.sqrt(np.sum((p[b_end] - p[s0]) ** 2)) >= 0.9 * far_d else far
            else:
                e = far
            e = max(e, s0 + 1)
            out[m, 0], out[m, 1] = s0, e
            m += 1
            s0 = e
        i = b + 1
    return out[:m]


def path_speed(p: np.ndarray, hz: float) -> np.ndarray:
    """Speed (m/s) at every sample of an evenly sampled path (central differences, one-sided at the ends)."""
    d = np.empty_like(p)
    d[1:-1] = (p[2:] - p[:-2]) / 2.0
    d[0], d[-1] = p[1] - p[0], p[-1] - p[-2]
    return np.sqrt((d * d).sum(1)) * hz


def segment(t: np.ndarray, p: np.ndarray, prm: StrokeParams, speed: Optional[np.ndarray] = None) -> list[Stroke]:
    """Straight strokes of an evenly sampled, smoothed path, in time order (``speed``: path_speed
    of ``p``, when the caller has it)."""
    n = len(t)
    if n < 3:
        return []
    speed = path_speed(p, prm.hz) if speed is None else speed
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    moving = speed > prm.v_rest
    strokes: list[Stroke] = []
    for s0, e in _cuts(np.ascontiguousarray(p), cum, moving, prm.straight_tol, prm.straight_slack, prm.sig_min):
        vec = p[e] - p[s0]
        strokes.append(Stroke(float(t[s0]), float(t[e]), vec, float(np.linalg.norm(vec)), float(cum[e] - cum[s0]),
                              float(speed[s0:e + 1].max()), int(s0), int(e), bool(e >= n - 2 and moving[-1])))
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


@numba.njit(cache=True)
def wiggle(seg: np.ndarray) -> float:
    """How far a stroke strays from a single smooth arc, as a fraction of its length: the RMS of
    its sideways deviation from the chord after fitting one bulge (a parabola through both ends).
    A swipe swept along an arc has none; a drawn curly bracket or a stroke with a hook has.
    (Compiled, in loops: numba's matrix products would need SciPy.)"""
    n, m = seg.shape
    chord = seg[n - 1] - seg[0]
    L = np.sqrt(np.sum(chord * chord))
    if n < 4 or L < 1e-6:
        return 0.0
    d = chord / L
    r = np.empty((n, m))            # sideways deviation of each sample from the chord
    b = np.empty(n)                 # the bulge's shape, s (1 - s), at each sample's place s along it
    for i in range(n):
        rel = seg[i] - seg[0]
        along = np.sum(rel * d)
        s = min(max(along / L, 0.0), 1.0)
        r[i] = rel - along * d
        b[i] = s * (1.0 - s)
    a = np.zeros(m)
    for i in range(n):
        a += b[i] * r[i]
    a /= max(np.sum(b * b), 1e-12)
    sq = 0.0
    for i in range(n):
        e = r[i] - b[i] * a
        sq += np.sum(e * e)
    return np.sqrt(sq / n) / L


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
    return float(dtw_distance(np.ascontiguousarray(q), _IDEAL[label], 6))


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
# What the other track (palm for a tip stroke, tip for a palm stroke) did during the stroke.
TRACKS = ("palm", "tip")
TRACK_FEATURES = ("from_tip", "other_along", "other_across", "other_peak_ratio")
# How the stroke moves (speed profile shape, turning, bulge) and how big it is beside the hand.
PROFILE_FEATURES = ("peak_at", "mean_speed_ratio", "turning", "bulge", "window_turning", "hand_size",
                    "log_length_hand")
# The window around the stroke (BEFORE_S before its start to AFTER_S after its end) resampled to
# TRAJECTORY_POINTS points, in the stroke's frame (along its direction, across it in the sensor's
# x-y plane, the third axis), from the stroke's start, divided by its length: the track itself
# ("own") and the other point's offset from it ("finger": how the finger moved against the palm).
# The speed inside the stroke at SPEED_POINTS instants, divided by its peak.
TRAJECTORY_POINTS, SPEED_POINTS = 10, 6
FRAME_AXES = ("along", "across", "third")
TRAJECTORY_FEATURES = tuple(f"{w}{i}_{a}" for w in ("own", "finger") for i in range(TRAJECTORY_POINTS)
                            for a in FRAME_AXES)
SPEED_FEATURES = tuple(f"speed{i}" for i in range(SPEED_POINTS))
CONTEXT_FEATURES = (OWN_FEATURES + tuple(f"{w}_{f}" for w in NEIGHBOURS for f in NEIGHBOUR_FEATURES)
                    + SURROUNDING_FEATURES + TRACK_FEATURES + PROFILE_FEATURES + TRAJECTORY_FEATURES
                    + SPEED_FEATURES)
_NAMED_FEATURES = CONTEXT_FEATURES[:CONTEXT_FEATURES.index(PROFILE_FEATURES[0])]   # context_features' dict
BEFORE_S, AFTER_S, MAX_GAP_S, NEAR_S = 1.0, 0.7, 2.0, 1.5


def _neighbour(o: Optional[Stroke], S: Stroke, gap: float) -> tuple[float, ...]:
    """NEIGHBOUR_FEATURES of stroke ``o`` seen from S (absent: zeros and the largest gap)."""
    if o is None or gap > MAX_GAP_S:
        return (0.0, 0.0, 0.0, 0.0, 0.0, MAX_GAP_S)
    u = o.direction
    return (1.0, float(u @ S.direction), float(u[1]), float(np.log(o.length / S.length)),
            float(np.log(max(o.peak, 1e-3) / max(S.peak, 1e-3))), float(max(gap, 0.0)))


_UNIT = {n: np.linspace(0.0, 1.0, n) for n in (8, 16, 10, 6)}     # the resampling grids used, made once


@numba.njit(cache=True)
def _resample_rows(x: np.ndarray, i0: float, i1: float, unit: np.ndarray) -> np.ndarray:
    out = np.empty((len(unit), x.shape[1]))
    last = len(x) - 1
    for r in range(len(unit)):
        q = i0 + (i1 - i0) * unit[r]
        k0 = min(int(q), last)
        k1 = min(k0 + 1, last)
        w = q - k0
        for c in range(x.shape[1]):
            out[r, c] = x[k0, c] * (1.0 - w) + x[k1, c] * w     # linear interpolation
    return out


def _resample(x: np.ndarray, i0: int, i1: int, n: int) -> np.ndarray:
    """``n`` points of the rows of ``x`` evenly spaced from sample ``i0`` to ``i1`` (interpolated;
    compiled: judging a stroke resamples five times, and numpy's per-call cost was most of it)."""
    unit = _UNIT[n] if n in _UNIT else np.linspace(0.0, 1.0, n)
    out = _resample_rows(np.ascontiguousarray(x, float).reshape(len(x), -1), float(i0), float(i1), unit)
    return out[:, 0] if x.ndim == 1 else out


@numba.njit(cache=True)
def turning(w: np.ndarray, min_step: float) -> float:
    """Total absolute turning (rad) of a resampled path, over steps of at least ``min_step`` m
    (a circle or a rotation turns by 2 pi, a swipe with its return by pi, a straight stroke by 0)."""
    total, have = 0.0, False
    prev = np.zeros(w.shape[1])
    for i in range(len(w) - 1):
        v = w[i + 1] - w[i]
        n = np.sqrt(np.sum(v * v))
        if n < min_step:
            continue
        u = v / n
        if have:
            total += np.arccos(min(max(np.sum(u * prev), -1.0), 1.0))
        prev, have = u, True
    return total


def stroke_frame(d: np.ndarray) -> np.ndarray:
    """Rows: the stroke's direction, across it in the sensor's x-y plane, the third axis (gates
    keep a candidate at least half in that plane, so the cross product never degenerates)."""
    across = np.array([-d[1], d[0], 0.0])          # (0, 0, 1) x d
    across /= max(float(np.hypot(d[0], d[1])), 1e-9)
    third = np.array([d[1] * across[2] - d[2] * across[1], d[2] * across[0] - d[0] * across[2],
                      d[0] * across[1] - d[1] * across[0]])     # d x across
    return np.stack([d, across, third])


def _profile(S: Stroke, track: "Track", a: int, b: int) -> tuple[list[float], np.ndarray]:
    """(PROFILE_FEATURES, then TRAJECTORY_FEATURES and SPEED_FEATURES as one array) of stroke S
    (window samples a..b)."""
    p, L = track.p, S.length
    v = track.speed[S.i0:S.i1 + 1]
    seg = _resample(p, S.i0, S.i1, 8)
    frame = stroke_frame(S.direction)
    hand = float(np.median(np.linalg.norm(track.other - p, axis=1)))
    profile = [float(np.argmax(v)) / max(len(v) - 1, 1), float(v.mean()) / max(S.peak, 1e-3),
               turning(seg, 0.05 * L), float((seg[3:5] - seg[0]).mean(0) @ frame[1]) / L,
               turning(_resample(p, a, b, 16), 0.05 * L), hand, float(np.log(L / max(hand, 0.03)))]
    own = (_resample(p, a, b, TRAJECTORY_POINTS) - p[S.i0]) @ frame.T / L
    offset = track.other - p
    finger = (_resample(offset, a, b, TRAJECTORY_POINTS) - offset[S.i0]) @ frame.T / L
    speed = _resample(v, 0, len(v) - 1, SPEED_POINTS) / max(S.peak, 1e-3)
    return profile, np.concatenate([own.ravel(), finger.ravel(), speed])   # own's rows, then finger's


@functools.cache
def compile_kernels() -> None:
    """Compile (or load from numba's cache) every compiled kernel of the detector, so the first
    stroke a person makes is judged in its usual time, not after seconds of compiling. Once per
    process: every node made after the first finds them ready."""
    t = np.arange(40) / 30.0
    p = np.ascontiguousarray(np.cumsum(np.full((40, 3), 0.01), axis=0))
    segment(t, p, StrokeParams())
    seg = _resample(p, 0, 39, 8)
    palm = np.concatenate([p, p], 1)[:, :3]     # the detector's palm: a strided view of palm + tip
    turning(seg, 0.001), wiggle(p[2:30]), wiggle(palm[2:30]), _resample(p[:, 0], 0, 39, SPEED_POINTS)
    dtw_distance(_IDEAL[_AX_NAMES[0]], _IDEAL[_AX_NAMES[1]], 6)
    compile_walk()


def _rest_run(rest: np.ndarray, start: int, step: int) -> int:
    """Samples at rest from ``start`` walking by ``step`` (-1 back, +1 forward)."""
    k, i = 0, start
    while 0 <= i < len(rest) and rest[i]:
        k, i = k + 1, i + step
    return k


@dataclass(frozen=True, slots=True)
class Track:
    """One followed point over the detector's history: which (TRACKS), its resampled path, its
    speed, its strokes, and the other point's path and speed on the same samples."""
    name: str
    p: np.ndarray
    speed: np.ndarray
    strokes: list
    other: np.ndarray
    other_speed: np.ndarray


def context_features(k: int, track: Track, t: np.ndarray, prm: StrokeParams) -> tuple[str, float, np.ndarray]:
    """(nearest swipe class, DTW distance to its ideal stroke, CONTEXT_FEATURES) of stroke k of ``track``."""
    strokes, p, speed = track.strokes, track.p, track.speed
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
    moved = track.other[S.i1] - track.other[S.i0]
    along = float(moved @ d)
    f.update(from_tip=float(track.name == "tip"), other_along=along / L,
             other_across=float(np.linalg.norm(moved - along * d)) / L,
             other_peak_ratio=float(track.other_speed[S.i0:S.i1 + 1].max()) / peak)
    profile, tail = _profile(S, track, a, b)
    return label, dist, np.concatenate([np.array([float(f[name]) for name in _NAMED_FEATURES] + profile), tail])


class Template(msgspec.Struct, forbid_unknown_fields=True):
    """One judged stroke of a user's own demonstrations (a personal profile): its class, whether it
    was the swipe demonstrated, its CONTEXT_FEATURES."""
    label: str
    swipe: bool
    features: list[float]


class Judge:
    """A candidate's probability: the boosted trees' (trees.py), moved by the user's own templates
    when there are any (a personal profile): its log-odds plus ``weight`` x (d_other - d_swipe) /
    (d_other + d_swipe), the distances (features standardised by the learning set's spread) to the
    nearest demonstrated swipe of the candidate's class and to the nearest other demonstrated
    stroke; a class never demonstrated is FAR. No trees (a model not fitted yet) gives 0."""

    def __init__(self, trees: Optional[BoostedTrees], templates: list[Template] = (), weight: float = 0.0) -> None:
        self.forest = Forest(trees)
        self.weight = weight if templates and trees is not None else 0.0
        if self.weight:
            self.mu, self.sd = self.forest.mu, self.forest.sd
            Z = (np.array([t.features for t in templates], float) - self.mu) / self.sd
            swipe = np.array([t.swipe for t in templates])
            self.others = Z[~swipe]
            self.swipes = {c: Z[swipe & (np.array([t.label for t in templates]) == c)] for c in AXES}

    def __call__(self, label: str, f: np.ndarray) -> float:
        return float(self.batch([label], np.asarray(f, float)[None])[0])

    def batch(self, labels: list[str], X: np.ndarray) -> np.ndarray:
        """Probabilities of many candidates at once (training, cross-validation)."""
        p = self.forest.batch(X)
        if not self.weight or not len(X):
            return p
        Z = (np.asarray(X, float) - self.mu) / self.sd
        d_other = _nearest(Z, self.others)
        d_swipe = np.array([_nearest(z[None], self.swipes.get(c, Z[:0]))[0] for z, c in zip(Z, labels)])
        evidence = (d_other - d_swipe) / np.maximum(d_other + d_swipe, 1e-9)
        z = np.log(np.clip(p, 1e-9, 1 - 1e-9) / np.clip(1 - p, 1e-9, 1)) + self.weight * evidence
        return 1.0 / (1.0 + np.exp(-np.clip(z, -40, 40)))


FAR = 1e6


def _nearest(Z: np.ndarray, T: np.ndarray) -> np.ndarray:
    """Distance from each row of Z to the nearest row of T (FAR when T is empty)."""
    if not len(T):
        return np.full(len(Z), FAR)
    return np.sqrt(((Z[:, None, :] - T[None]) ** 2).sum(-1).min(1))


class History:
    """A hand's recent samples: times and (palm x, y, z, tip x, y, z) in numpy buffers that grow
    in place (no list to convert at every decision); samples older than ``keep_s`` before the
    newest are dropped when the buffer fills, out-of-order or duplicate samples at once."""

    def __init__(self, keep_s: float, capacity: int = 512) -> None:
        self.keep_s = keep_s
        self.t = np.empty(capacity)
        self.p = np.empty((capacity, 6))
        self.n = 0

    @property
    def last(self) -> float:
        return float(self.t[self.n - 1]) if self.n else -np.inf

    def push(self, t: float, sample) -> None:
        if t <= self.last:
            return
        if self.n == len(self.t):
            k = int(np.searchsorted(self.t[:self.n], t - self.keep_s))
            self.t[:self.n - k], self.p[:self.n - k] = self.t[k:self.n].copy(), self.p[k:self.n].copy()
            self.n -= k
            if self.n > len(self.t) // 2:          # a fast sensor: more room
                self.t = np.concatenate([self.t, np.empty(len(self.t))])
                self.p = np.concatenate([self.p, np.empty_like(self.p)])
        self.t[self.n] = t
        self.p[self.n] = sample
        self.n += 1

    def since(self, t0: float) -> tuple[np.ndarray, np.ndarray]:
        """(times, samples) from ``t0`` on (views)."""
        k = int(np.searchsorted(self.t[:self.n], t0))
        return self.t[k:self.n], self.p[k:self.n]


class StrokeDetector:
    """Streaming swipe decisions for one hand: ``push`` palm (and index tip) samples; a decision
    at ``now`` is ``queue(now)``, then ``judge_queued()`` if it queued strokes (else ``none``)."""

    def __init__(self, params: StrokeParams, judge: Judge, judged: Optional[list[Candidate]] = None) -> None:
        self.prm = params
        self.judge = judge
        self.judged = judged
        self.classes = list(DYNAMIC_GESTURES)
        self.reset()

    def reset(self) -> None:
        self.history = History(self.prm.history_s + 0.2)
        self.judged_until = dict.fromkeys(TRACKS, -np.inf)   # per track: strokes ending before this are judged
        self.fired = (np.inf, -np.inf)                       # span of the last stroke fired
        self.queued: list = []                               # (track, stroke index) due for judgement
        self.queued_at, self.queued_t = -np.inf, np.zeros(0)  # when they were queued, the path's times

    def push(self, t: float, palm, tip=None) -> None:
        """One sample; ``tip`` None: the hand has no fingertip to follow (it moves with the palm)."""
        self.history.push(t, (*palm, *(palm if tip is None else tip)))

    def none(self, now: float) -> Decision:
        """The decision that no swipe fired."""
        s = {c: 0.0 for c in self.classes}
        s[NO_GESTURE] = 1.0
        return Decision(NO_GESTURE, s, float("inf"), now - 1.0)

    def _path(self, now: float) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """(times, palm, tip): the last ``history_s`` resampled to ``hz`` ending at ``now`` and smoothed."""
        prm = self.prm
        T, P = self.history.since(now - self.history.keep_s)
        if len(T) < 3:
            return None
        n = int(np.floor((now - max(T[0], now - prm.history_s)) * prm.hz)) + 1
        if n < 4:
            return None
        t = now - (n - 1 - np.arange(n)) / prm.hz
        p = _smooth(np.stack([np.interp(t, T, P[:, j]) for j in range(6)], 1), max(1, int(round(prm.smooth_s * prm.hz))) | 1)
        return t, p[:, :3], p[:, 3:]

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

    def _tracks(self, t: np.ndarray, palm: np.ndarray, tip: np.ndarray) -> list[Track]:
        """The palm's track, and the tip's unless it moved rigidly with the palm."""
        prm = self.prm
        v_palm = path_speed(palm, prm.hz)
        points = [("palm", palm, v_palm, tip, None)]
        if float(np.ptp(tip - palm, axis=0).max()) >= prm.rigid_m:
            v_tip = path_speed(tip, prm.hz)
            points = [("palm", palm, v_palm, tip, v_tip), ("tip", tip, v_tip, palm, v_palm)]
        return [Track(name, p, v, segment(t, p, prm, v), o, v if vo is None else vo) for name, p, v, o, vo in points]

    def queue(self, now: float) -> bool:
        """The first half of a decision: cut the path into strokes and queue those due for
        judgement, each track's in order (``judge_queued`` judges them); False when none is due
        (the decision is ``none``). Apart, the two halves never fall on one frame (the node)."""
        prm = self.prm
        self.queued = []
        path = self._path(now)
        if path is None:
            return False
        until = dict(self.judged_until)                      # as judge_queued will have moved it
        for track in self._tracks(*path):
            for k, S in enumerate(track.strokes):
                if S.t1 <= until[track.name] + 0.1 or S.moving or S.length < prm.min_len:
                    continue
                if self._must_wait(k, track.strokes, now):
                    break                                   # judge a track's strokes in order
                until[track.name] = S.t1
                self.queued.append((track, k))
        self.queued_at, self.queued_t = now, path[0]
        return bool(self.queued)

    def judge_queued(self) -> Decision:
        """The second half: the queued strokes judged in order; the first that fires is the
        decision, and the strokes after it wait for the next one."""
        prm, now, t = self.prm, self.queued_at, self.queued_t
        queued, self.queued = self.queued, []
        for track, k in queued:
            S = track.strokes[k]
            self.judged_until[track.name] = S.t1
            if not passes_gates(S, prm):
                continue                                    # gated out: not a swipe, nothing to learn
            label, dist, f = context_features(k, track, t, prm)
            prob = self.judge(label, f)
            if self.judged is not None:
                self.judged.append(Candidate(S.t0, S.t1, label, f, prob, now))
            twin = S.t0 < self.fired[1] and S.t1 > self.fired[0]   # the fired swipe seen by the other point
            if prob >= (prm.p_fire_tip if track.name == "tip" else prm.p_fire) and not twin:
                self.fired = (S.t0, S.t1)
                scores = {c: 0.0 for c in self.classes}
                scores[label] = prob
                scores[NO_GESTURE] = 1.0 - prob
                return Decision(label, scores, dist, S.t0)
        return self.none(now)
