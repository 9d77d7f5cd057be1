"""Human arm-motion primitives for the palm: minimum-jerk transitions, swipes with bell-shaped
speed profiles, and the other motions people make in front of a sensor (taps, shakes, circles,
drawn strokes, grabs and rotations that barely move the palm). Sensor frame, metres.

``Style`` holds what differs between simulated users: tempo, amplitude, curvature of strokes,
tremor. Paths are functions of time sampled at any rate.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from schemas.domain import domain

SWIPE_DIRS = domain().swipe_directions  # sensor axes
NEGATIVE_MOTIONS = ("tap", "shake", "circle", "v", "zigzag", "square", "triangle", "grab", "roll",
                    "drift", "wave", "push")
# Drawn shapes made of strokes that flow into each other (demonstrations of what is not a swipe):
# each corner is a new submovement overlapping the previous one or after a short pause.
DRAWN_MOTIONS = ("rectangle", "poly3d", "caret", "check", "star", "cross", "bracket", "curly", "arc",
                 "scratch")
SWIPE_VARIANTS = ("plain", "windup", "rise", "return", "back_down")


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


def submovements(moves):
    """Superposed minimum-jerk submovements [(start time, duration, displacement (3,))] -> f(t):
    the way people blend one stroke into the next (a corner is rounded when they overlap)."""
    moves = [(float(a), float(d), np.asarray(v, float)) for a, d, v in moves]

    def f(t):
        t = np.asarray(t, float)
        out = np.zeros((len(t), 3))
        for a, d, v in moves:
            out += minjerk((t - a) / d)[:, None] * v
        return out
    return max(a + d for a, d, _ in moves), f


def _chain(rng, style, vectors, speed=(0.25, 0.6), overlap=(-0.25, 0.35)):
    """Strokes along ``vectors`` one after another: each lasts about its length / speed, the next
    starts before the previous ends (overlap > 0, a rounded corner) or after a pause (< 0)."""
    moves, t = [], 0.0
    for v in vectors:
        v = np.asarray(v, float)
        d = style.tempo * max(0.25, np.linalg.norm(v) / rng.uniform(*speed) * 1.4)
        moves.append((t, d, v))
        t += d * (1.0 - rng.uniform(*overlap))
    return submovements(moves)


def drawn_path(kind: str, rng: np.random.Generator, style: Style):
    """(duration, f) of a drawn shape (DRAWN_MOTIONS), in a plane facing the sensor, turned a little."""
    a = style.amplitude * rng.uniform(0.08, 0.2)
    ex, ey, ez = np.eye(3)
    sx = rng.choice([-1.0, 1.0])
    if kind == "rectangle":
        w, h = a * rng.uniform(0.8, 1.6), a * rng.uniform(0.6, 1.2)
        vs = [sx * w * ex, -h * ey, -sx * w * ex, h * ey]
        k = int(rng.integers(0, 4))
        vs = vs[k:] + vs[:k]
    elif kind == "poly3d":
        axes = [ex, ey, ez]
        order = rng.permutation(3)
        vs = [rng.choice([-1.0, 1.0]) * a * rng.uniform(0.7, 1.3) * axes[k] for k in order]
    elif kind == "caret":
        vs = [a * (sx * 0.6 * ex + ey), a * (sx * 0.6 * ex - ey)]
    elif kind == "check":
        vs = [a * 0.5 * (sx * 0.5 * ex - ey), a * (sx * 0.8 * ex + 1.2 * ey)]
    elif kind == "star":
        ang = np.radians(72 + 144 * np.arange(5))
        pts = np.stack([np.cos(ang), np.sin(ang), np.zeros(5)], 1)
        pts = np.concatenate([pts, pts[:1]]) * a
        pts[:, 0] *= sx
        vs = list(np.diff(pts, axis=0))
    elif kind == "cross":
        vs = [a * (sx * ex - ey), a * (-sx * 0.2 * ex + ey) + 0.02 * ez, a * (-sx * ex - ey)]
    elif kind == "bracket":
        w = a * rng.uniform(0.3, 0.6)
        vs = [-sx * w * ex, -a * 1.5 * ey, sx * w * ex]
    elif kind == "scratch":
        n = int(rng.integers(3, 6))
        vs = [(sx if i % 2 == 0 else -sx) * a * rng.uniform(0.8, 1.2) * ex - a * 0.15 * ey for i in range(n)]
    elif kind in ("curly", "arc"):
        h = a * rng.uniform(1.2, 2.0)
        bump = a * rng.uniform(0.15, 0.4) * sx
        dur = style.tempo * h / rng.uniform(0.2, 0.45) * 1.4
        vertical = kind == "curly" or rng.uniform() < 0.5
        main, side = (-ey, ex) if vertical else (sx * ex, ey)
        if kind == "arc":
            bump = a * rng.uniform(0.35, 0.7) * sx

        def f(t, h=h, dur=dur, bump=bump, main=main, side=side, kind=kind):
            m = minjerk(np.asarray(t, float) / dur)
            b = np.sin(np.pi * m) if kind == "arc" else np.sin(2 * np.pi * m) * np.sign(0.5 - m) * np.sin(np.pi * m)
            return (m * h)[:, None] * main + (bump * b)[:, None] * side
        return dur, f
    else:
        raise ValueError(f"unknown drawn motion {kind!r}")
    tilt = rot_small(rng, 15.0)
    return _chain(rng, style, [tilt @ v for v in vs])


def rot_small(rng, deg):
    """A random rotation of about ``deg`` degrees RMS."""
    w = rng.normal(0, np.radians(deg), 3)
    th = np.linalg.norm(w)
    if th < 1e-12:
        return np.eye(3)
    k = w / th
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(th) * K + (1 - np.cos(th)) * K @ K


def swipe_demo_path(kind: str, variant: str, rng: np.random.Generator, style: Style, sweep: float = 0.5):
    """(duration, f, stroke start, stroke end) of a swipe as people perform it: ``plain``; with a
    ``windup`` (a smaller opposite movement and a pause first, the way the simulated operator
    gets into position); after a ``rise`` (the hand lifted into place, flowing into the sideways
    stroke); followed by a ``return`` (the hand swung back part of the way) or a swing
    ``back_down``; with probability ``sweep`` along an arc. Stroke start/end: when the swipe
    stroke itself begins and ends."""
    dur, f = motion_path(kind, rng, style)
    rest = 0.0
    main = f(np.array([dur]))[0]
    sdur = dur
    # motion_path's swipe ends with a rest; the stroke itself is shorter
    for k in range(1, 40):
        if np.linalg.norm(f(np.array([dur - 0.01 * k]))[0] - main) > 1e-6:
            sdur = dur - 0.01 * (k - 1)
            break
    rest = dur - sdur
    L = np.linalg.norm(main)
    moves = []
    t0 = 0.0
    if variant == "windup":
        wd = style.tempo * rng.uniform(0.3, 0.5)
        moves.append((0.0, wd, -main * rng.uniform(0.3, 0.6)))
        t0 = wd + style.tempo * rng.uniform(0.12, 0.35)
    elif variant == "rise" and abs(main[0]) > abs(main[1]):
        rv = np.array([rng.normal(0, 0.02), rng.uniform(0.05, 0.18), rng.normal(-0.02, 0.03)])
        rd = style.tempo * rng.uniform(0.35, 0.7)
        moves.append((0.0, rd, rv))
        t0 = rd * rng.uniform(0.5, 1.1)
    moves.append((t0, sdur, main))
    if rng.uniform() < sweep:
        # the forearm sweeps about the elbow: the palm (or the wrist) travels an arc, bulging
        # up to a third of the stroke length (real Leap swipes: chord / path 0.83-0.95)
        side = np.array([0.0, 1.0, 0.0]) if abs(main[0]) > abs(main[1]) else np.array([rng.choice([-1.0, 1.0]), 0.0, 0.0])
        h = L * rng.uniform(0.1, 0.35) * (1.0 if side[1] > 0 and rng.uniform() < 0.8 else -1.0)
        moves.append((t0, sdur / 2, side * h))
        moves.append((t0 + sdur / 2, sdur / 2, -side * h))
    end = t0 + sdur
    if variant in ("return", "back_down"):
        back = -main * rng.uniform(0.5, 1.0)
        if variant == "back_down" and abs(main[0]) > abs(main[1]):
            back = back + np.array([0.0, -rng.uniform(0.3, 0.8) * L, 0.0])
        rdur = sdur * rng.uniform(0.9, 1.6)
        moves.append((end + rng.uniform(-0.1, 0.25) * style.tempo, rdur, back))
    total, g = submovements(moves)
    return total + rest, g, t0, end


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
        # A swipe command ends with the hand briefly at rest before it does anything else (the
        # path returned stays at the end for ``rest``): a drawn stroke flows on into the next.
        rest = style.tempo * rng.uniform(0.2, 0.3)
        return dur + rest, lambda t: stroke(t, np.zeros(3), u * length, dur, bulge)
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
    if kind in DRAWN_MOTIONS:
        return drawn_path(kind, rng, style)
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
                    pre=(0.3, 0.9), post=(0.3, 0.9), noise_mm: float = 1.0, ret: float = 0.0,
                    variant: str | None = None):
    """A hand held still, one motion, held again: (times, positions, motion start, motion end).
    With probability ``ret`` a swipe is a flick: the hand comes back part of the way after it.
    ``variant`` (swipes only, SWIPE_VARIANTS) picks how the swipe is performed; the motion start
    and end returned are those of the swipe stroke itself."""
    if kind in SWIPE_DIRS:
        if variant is None:
            variant = "return" if rng.uniform() < ret else "plain"
        total_motion, f, s0, s1 = swipe_demo_path(kind, variant, rng, style)
    else:
        total_motion, f = motion_path(kind, rng, style)
        s0, s1 = 0.0, total_motion
    t_pre, t_post = rng.uniform(*pre), rng.uniform(*post)
    total = t_pre + total_motion + t_post
    t = np.arange(0.0, total, 1.0 / fps)
    home = np.array([rng.uniform(-0.08, 0.08), rng.uniform(0.15, 0.3), rng.uniform(-0.08, 0.08)])
    pos = home + f(np.clip(t - t_pre, 0.0, total_motion))
    pos = pos + tremor(rng, len(t), fps, style.tremor_mm) + rng.normal(0, noise_mm / 1000, pos.shape)
    return t, pos, t_pre + s0, t_pre + s1
