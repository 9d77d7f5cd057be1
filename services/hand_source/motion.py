"""Human arm-motion primitives for the palm: minimum-jerk transitions, swipes with bell-shaped
speed profiles, and the other motions people make in front of a sensor (taps, shakes, circles,
drawn strokes, grabs and rotations that barely move the palm). Sensor frame, metres.

``Style`` holds what differs between simulated users: tempo, amplitude, curvature of strokes,
tremor. Paths are functions of time sampled at any rate.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SWIPE_DIRS = {"swipe_left": (-1.0, 0.0, 0.0), "swipe_right": (1.0, 0.0, 0.0),
              "swipe_up": (0.0, 1.0, 0.0), "swipe_down": (0.0, -1.0, 0.0)}
NEGATIVE_MOTIONS = ("tap", "shake", "circle", "v", "zigzag", "square", "triangle", "grab", "roll",
                    "drift", "wave", "push")


def minjerk(s):
    """Minimum-jerk position profile on s in [0, 1] (zero velocity and acceleration at both ends)."""
    s = np.clip(s, 0.0, 1.0)
    return s * s * s * (10.0 + s * (-15.0 + 6.0 * s))


@dataclass
class Style:
    tempo: float = 1.0        # >1 slower movements
    amplitude: float = 1.0    # scale of strokes
    curvature: float = 0.08   # sideways bulge of straight strokes, fraction of their length
    tremor_mm: float = 1.2    # slow physiological tremor / drift
    hold_s: float = 0.8

    @classmethod
    def sample(cls, rng: np.random.Generator) -> "Style":
        return cls(tempo=float(rng.uniform(0.75, 1.35)), amplitude=float(rng.uniform(0.7, 1.3)),
                   curvature=float(rng.uniform(-0.15, 0.15)), tremor_mm=float(rng.uniform(0.5, 2.0)),
                   hold_s=float(rng.uniform(0.6, 1.0)))


def _perp(u: np.ndarray) -> np.ndarray:
    ref = np.array([0.0, 0.0, 1.0]) if abs(u[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    p = np.cross(u, ref)
    return p / np.linalg.norm(p)


def stroke(t, start, end, duration, bulge=0.0):
    """Minimum-jerk straight stroke from start to end with an optional sideways arc (m at the
    middle), evaluated at times t (s, 0 = stroke start)."""
    start, end = np.asarray(start, float), np.asarray(end, float)
    s = np.clip(np.asarray(t, float) / duration, 0.0, 1.0)
    m = minjerk(s)[..., None]
    u = end - start
    length = np.linalg.norm(u)
    side = _perp(u / length) if length > 1e-9 else np.zeros(3)
    return start + m * u + bulge * np.sin(np.pi * m) * side


def polyline(t, points, duration):
    """A drawn stroke through ``points`` (K, 3): one minimum-jerk profile along the whole
    polyline's arc length, so the hand slows only at the ends, not at each corner."""
    pts = np.asarray(points, float)
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    s = minjerk(np.asarray(t, float) / duration) * cum[-1]
    return np.stack([np.interp(s, cum, pts[:, k]) for k in range(3)], axis=1)


def motion_path(kind: str, rng: np.random.Generator, style: Style) -> tuple[float, callable]:
    """(duration, f(t) -> (len(t), 3) displacement from the start) for a swipe or another motion."""
    amp = style.amplitude
    if kind in SWIPE_DIRS:
        u = np.asarray(SWIPE_DIRS[kind])
        ang = rng.normal(0, 15) * np.pi / 180        # people do not swipe exactly along an axis,
        perp = np.array([-u[1], u[0], 0.0])          # and lift the arm on horizontal swipes
        lift = np.array([0.0, rng.normal(0.1, 0.2) * abs(u[0]), rng.normal(0, 0.15)])
        u = np.cos(ang) * u + np.sin(ang) * perp + lift
        u /= np.linalg.norm(u)
        length = amp * rng.uniform(0.10, 0.32)
        dur = style.tempo * rng.uniform(0.3, 1.0) * (0.6 + length / 0.25 * 0.4)
        bulge = (style.curvature + rng.normal(0, 0.05)) * length
        return dur, lambda t: stroke(t, np.zeros(3), u * length, dur, bulge)
    if kind == "tap":
        n = int(rng.integers(1, 4))
        depth = amp * rng.uniform(0.02, 0.06)
        per = style.tempo * rng.uniform(0.25, 0.45)
        d = np.array([0.0, -0.6, -0.8]) + rng.normal(0, 0.2, 3)
        d /= np.linalg.norm(d)
        return n * per, lambda t: (depth * np.sin(np.pi * np.clip(np.asarray(t) / per, 0, n)) ** 2)[:, None] * d
    if kind in ("shake", "wave"):
        n = int(rng.integers(2, 5))
        a = amp * (rng.uniform(0.02, 0.06) if kind == "shake" else rng.uniform(0.04, 0.10))
        per = style.tempo * (rng.uniform(0.18, 0.3) if kind == "shake" else rng.uniform(0.3, 0.5))
        axis = np.array([1.0, rng.normal(0, 0.2), rng.normal(0, 0.2)])
        axis /= np.linalg.norm(axis)
        return n * per, lambda t: (a * np.sin(2 * np.pi * np.clip(np.asarray(t), 0, n * per) / per))[:, None] * axis
    if kind == "circle":
        r = amp * rng.uniform(0.04, 0.12)
        dur = style.tempo * rng.uniform(0.8, 1.6)
        turns = rng.uniform(0.8, 1.3)
        sgn = rng.choice([-1, 1])
        plane = rng.choice([0, 1])
        def f(t, r=r, dur=dur):
            ph = 2 * np.pi * turns * minjerk(np.asarray(t) / dur) * sgn
            c, s = r * (np.cos(ph) - 1), r * np.sin(ph)
            return np.stack([c, s, np.zeros_like(c)] if plane == 0 else [c, np.zeros_like(c), s], axis=1)
        return dur, f
    if kind in ("v", "zigzag", "square", "triangle"):
        size = amp * rng.uniform(0.08, 0.2)
        shapes = {"v": [(0, 0), (0.5, -1), (1, 0)], "zigzag": [(0, 0), (1, 0), (0, -0.5), (1, -0.5)],
                  "square": [(0, 0), (1, 0), (1, -1), (0, -1), (0, 0)], "triangle": [(0, 0), (1, 0), (0.5, 0.9), (0, 0)]}
        pts = np.array([(x * size, y * size, 0.0) for x, y in shapes[kind]])
        if rng.uniform() < 0.5:
            pts[:, 0] *= -1
        dur = style.tempo * rng.uniform(0.3, 0.55) * (len(pts) - 1)
        return dur, lambda t: polyline(t, pts, dur)
    if kind in ("grab", "roll", "drift"):
        dur = style.tempo * rng.uniform(0.5, 1.2)
        end = rng.normal(0, 0.012 if kind != "drift" else 0.025, 3)
        return dur, lambda t: stroke(t, np.zeros(3), end, dur)
    if kind == "push":
        dur = style.tempo * rng.uniform(0.4, 0.8)
        end = np.array([rng.normal(0, 0.02), rng.normal(-0.03, 0.02), -amp * rng.uniform(0.06, 0.15)])
        return dur, lambda t: np.where((np.asarray(t) < dur / 2)[:, None], stroke(t, np.zeros(3), end, dur / 2),
                                       stroke(np.asarray(t) - dur / 2, end, np.zeros(3), dur / 2))
    raise ValueError(f"unknown motion {kind!r}")


def tremor(rng: np.random.Generator, n: int, fps: float, mm: float) -> np.ndarray:
    """Slow tremor and drift (n, 3) m: a low-pass filtered random walk of about ``mm`` RMS."""
    if n == 0:
        return np.zeros((0, 3))
    alpha = np.exp(-2 * np.pi * 1.5 / fps)
    w = rng.normal(0, 1, size=(n, 3))
    out = np.empty_like(w)
    acc = w[0]
    for i in range(n):
        acc = alpha * acc + (1 - alpha) * w[i]
        out[i] = acc
    std = out.std() + 1e-12
    return out / std * mm / 1000.0


def demo_trajectory(kind: str, rng: np.random.Generator, style: Style, fps: float = 60.0,
                    pre=(0.3, 0.9), post=(0.3, 0.9), noise_mm: float = 1.0, ret: float = 0.0):
    """A hand held still, one motion, held again: (times, positions, motion start, motion end).
    With probability ``ret`` a swipe is a flick: the hand comes back part of the way after it
    (the motion end returned is still the end of the swipe stroke itself)."""
    dur, f = motion_path(kind, rng, style)
    if kind in SWIPE_DIRS and rng.uniform() < ret:      # flick and bring the hand back
        pause = rng.uniform(0.0, 0.3)
        back = rng.uniform(0.5, 1.0)
        rdur = dur * rng.uniform(1.0, 1.6)
        out = f(np.array([dur]))[0]
        fwd = f
        def f(t, fwd=fwd, out=out):
            t = np.asarray(t, float)
            r = stroke(t - dur - pause, out, out * (1 - back), rdur)
            return np.where((t <= dur + pause)[:, None], fwd(np.minimum(t, dur)), r)
        total_motion = dur + pause + rdur
    else:
        total_motion = dur
    t_pre, t_post = rng.uniform(*pre), rng.uniform(*post)
    total = t_pre + total_motion + t_post
    t = np.arange(0.0, total, 1.0 / fps)
    home = np.array([rng.uniform(-0.08, 0.08), rng.uniform(0.15, 0.3), rng.uniform(-0.08, 0.08)])
    pos = home + f(np.clip(t - t_pre, 0.0, total_motion))
    pos = pos + tremor(rng, len(t), fps, style.tremor_mm) + rng.normal(0, noise_mm / 1000, pos.shape)
    return t, pos, t_pre, t_pre + dur
