"""Dynamic time warping of palm-trajectory windows against learned templates (numba).

A window is the palm path over the last ``window_s`` (about 1 s) resampled to ``hz`` (20 Hz):
``N = round(window_s * hz)`` points. Before matching it is normalised for position (mean removed)
and scale (divided by its largest extent over x, y, z); DTW absorbs differences in speed and in
where the stroke sits inside the window. The distance is the warping path's summed point
distance divided by the path length, so it does not grow with N.

Templates come with their labels; a label that is not a swipe (``none`` templates, learned from
demonstrations of other motions) makes a window that resembles it a rejection. Scores are a
softmax over classes of ``-distance / temperature`` with ``none`` at ``min(threshold, nearest
none template)``: a fitted temperature makes them calibrated probabilities.
"""
from __future__ import annotations

import json
from pathlib import Path

import numba
import numpy as np

from schemas.gesture import DYNAMIC_GESTURES, NO_GESTURE


@numba.njit(cache=True, fastmath=True)
def dtw_distance(a: np.ndarray, b: np.ndarray, band: int) -> float:
    """Path-length-normalised DTW distance between (n, 3) and (m, 3) with a Sakoe-Chiba band."""
    n, m = a.shape[0], b.shape[0]
    inf = 1e18
    cost = np.full((n + 1, m + 1), inf)
    steps = np.zeros((n + 1, m + 1))
    cost[0, 0] = 0.0
    for i in range(1, n + 1):
        lo = max(1, i - band)
        hi = min(m, i + band)
        for j in range(lo, hi + 1):
            dx = a[i - 1, 0] - b[j - 1, 0]
            dy = a[i - 1, 1] - b[j - 1, 1]
            dz = a[i - 1, 2] - b[j - 1, 2]
            d = np.sqrt(dx * dx + dy * dy + dz * dz)
            best = cost[i - 1, j - 1]
            s = steps[i - 1, j - 1]
            if cost[i - 1, j] < best:
                best = cost[i - 1, j]
                s = steps[i - 1, j]
            if cost[i, j - 1] < best:
                best = cost[i, j - 1]
                s = steps[i, j - 1]
            cost[i, j] = best + d
            steps[i, j] = s + 1.0
    return cost[n, m] / steps[n, m]


@numba.njit(cache=True)
def dtw_many(q: np.ndarray, templates: np.ndarray, band: int) -> np.ndarray:
    out = np.empty(templates.shape[0])
    for k in range(templates.shape[0]):
        out[k] = dtw_distance(q, templates[k], band)
    return out


@numba.njit(cache=True)
def dtw_matrix(A: np.ndarray, B: np.ndarray, band: int) -> np.ndarray:
    out = np.empty((A.shape[0], B.shape[0]))
    for i in range(A.shape[0]):
        for k in range(B.shape[0]):
            out[i, k] = dtw_distance(A[i], B[k], band)
    return out


def resample(times: np.ndarray, pos: np.ndarray, end: float, window_s: float = 1.0, hz: float = 20.0) -> np.ndarray:
    """The path at ``N`` evenly spaced times ending at ``end`` (linear interpolation, clamped)."""
    n = int(round(window_s * hz))
    tq = end - (n - 1 - np.arange(n)) / hz
    return np.stack([np.interp(tq, times, pos[:, k]) for k in range(3)], axis=1)


def normalise(w: np.ndarray) -> tuple[np.ndarray, float]:
    """(normalised window, extent in m): mean removed, divided by the largest axis range."""
    extent = float((w.max(axis=0) - w.min(axis=0)).max())
    return (w - w.mean(axis=0)) / max(extent, 1e-6), extent


class TemplateSet:
    """Templates, their labels and the decision parameters, stored as one .npz."""

    def __init__(self, templates: np.ndarray, labels: list[str], threshold: float, temperature: float,
                 min_extent: float = 0.06, band: int = 6, window_s: float = 1.0, hz: float = 20.0,
                 meta: dict | None = None, settle_s: float = 0.2, settle_frac: float = 0.2):
        self.templates = np.ascontiguousarray(templates, dtype=np.float64)
        self.labels = list(labels)
        self.threshold = float(threshold)
        self.temperature = float(temperature)
        self.min_extent = float(min_extent)
        self.band = int(band)
        self.window_s = float(window_s)
        self.hz = float(hz)
        self.meta = meta or {}
        self.settle_s = float(settle_s)
        self.settle_frac = float(settle_frac)
        self.classes = [c for c in DYNAMIC_GESTURES if c in self.labels]
        lab = np.array(self.labels)
        self._class_idx = [np.flatnonzero(lab == c) for c in self.classes]
        self._none_idx = np.flatnonzero(~np.isin(lab, self.classes))

    def save(self, path: str | Path) -> None:
        header = dict(labels=self.labels, threshold=self.threshold, temperature=self.temperature,
                      min_extent=self.min_extent, band=self.band, window_s=self.window_s, hz=self.hz,
                      meta=self.meta, settle_s=self.settle_s, settle_frac=self.settle_frac)
        np.savez_compressed(path, templates=self.templates.astype(np.float32),
                            header=np.frombuffer(json.dumps(header).encode(), dtype=np.uint8))

    @classmethod
    def load(cls, path: str | Path) -> "TemplateSet":
        with np.load(path) as z:
            h = json.loads(bytes(z["header"]).decode())
            return cls(z["templates"], h["labels"], h["threshold"], h["temperature"], h["min_extent"],
                       h["band"], h["window_s"], h["hz"], h.get("meta"), h.get("settle_s", 0.2),
                       h.get("settle_frac", 0.2))

    def settled(self, window: np.ndarray, extent: float) -> bool:
        """The hand has come to rest at the end of the window: over the last ``settle_s`` it
        travelled less than ``settle_frac`` of the window's extent (a stroke inside a drawing
        flows into the next one; a swipe command ends)."""
        k = max(2, int(round(self.settle_s * self.hz)) + 1)
        tail = np.linalg.norm(np.diff(window[-k:], axis=0), axis=1).sum()
        return bool(tail < self.settle_frac * extent)

    def distances(self, q: np.ndarray) -> np.ndarray:
        return dtw_many(q, self.templates, self.band)

    def decide(self, window: np.ndarray) -> tuple[str, dict[str, float], float]:
        """(label, calibrated scores incl. none, distance to the best swipe template)."""
        q, extent = normalise(window)
        if extent < self.min_extent or not self.settled(window, extent):
            scores = {c: 0.0 for c in self.classes}
            scores[NO_GESTURE] = 1.0
            return NO_GESTURE, scores, float("inf")
        d = self.distances(q)
        per_class = np.array([d[i].min() for i in self._class_idx])
        none_d = min(self.threshold, float(d[self._none_idx].min()) if len(self._none_idx) else np.inf)
        z = -np.append(per_class, none_d) / self.temperature
        z = np.exp(z - z.max())
        z /= z.sum()
        scores = {c: float(v) for c, v in zip(self.classes + [NO_GESTURE], z)}
        k = int(z.argmax())
        label = self.classes[k] if k < len(self.classes) else NO_GESTURE
        return label, scores, float(per_class.min())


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


def load_swipe_model(path: str | Path):
    """The swipe model in a templates .npz: a TemplateSet (DTW templates) or, for files written
    by the stroke detector's training, strokes.StrokeParams."""
    with np.load(path) as z:
        h = json.loads(bytes(z["header"]).decode())
    if h.get("kind") == "strokes":
        from .strokes import StrokeParams

        return StrokeParams.from_header(h)
    return TemplateSet.load(path)


def make_detector(model, confirm: int = 2, refractory_s: float = 0.8):
    """A streaming detector for ``model`` (TemplateSet or StrokeParams)."""
    if getattr(model, "kind", None) == "strokes":
        from .strokes import StrokeDetector

        return StrokeDetector(model)
    return SwipeDetector(model, confirm, refractory_s)


def default_templates_path() -> Path:
    from runtime.service import data_dir

    return data_dir() / "templates" / "swipes.npz"


class SwipeDetector:
    """Streaming decisions for one hand: palm samples in, a decision every call to ``decide``.

    A swipe fires when ``confirm`` consecutive decisions agree on it; after firing, swipes are
    suppressed for ``refractory_s`` (the hand's way back, the rest of the same stroke). No decision
    is made before the hand has been seen for ``min_history`` of the window (a hand entering the
    field is not a swipe)."""

    def __init__(self, templates: TemplateSet, confirm: int = 2, refractory_s: float = 0.8,
                 min_history: float = 0.9) -> None:
        self.ts = templates
        self.confirm = confirm
        self.refractory_s = refractory_s
        self.min_history = min_history
        self.reset()

    def reset(self) -> None:
        self.times: list[float] = []
        self.pos: list[tuple] = []
        self.streak_label = NO_GESTURE
        self.streak = 0
        self.last_fire = -np.inf

    def push(self, t: float, p) -> None:
        push_sample(self.times, self.pos, t, p, self.ts.window_s + 0.3)

    def decide(self, now: float):
        """(label fired or none, scores, distance, window start) at time ``now``."""
        start = now - self.ts.window_s
        none = {c: 0.0 for c in self.ts.classes}
        none[NO_GESTURE] = 1.0
        if len(self.times) < 3 or now - self.times[0] < self.min_history * self.ts.window_s:
            return NO_GESTURE, none, float("inf"), start
        w = resample(np.asarray(self.times), np.asarray(self.pos), now, self.ts.window_s, self.ts.hz)
        label, scores, dist = self.ts.decide(w)
        if label == self.streak_label:
            self.streak += 1
        else:
            self.streak_label, self.streak = label, 1
        fired = NO_GESTURE
        if label != NO_GESTURE and self.streak >= self.confirm and now - self.last_fire >= self.refractory_s:
            fired = label
            self.last_fire = now
        return fired, scores, dist, start
