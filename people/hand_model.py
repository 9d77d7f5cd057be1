"""A kinematic hand: anthropometric bone lengths scaled per simulated user, joint limits, left and
right, producing Leap-style skeletons (metres, sensor frame: x right, y up, z toward the user).

Everything is vectorised over a batch of N hands so that training sets of 10^5 hands are generated
in seconds; the operator uses the same code with N = 1.

Hand-local frame (built as a right hand): x = thumb side, y = direction (wrist -> fingers),
z = palm normal (out of the palm). A hand is placed in the sensor frame by its palm position,
direction ``d`` and normal ``n``: ``p = palm + x * s (d x n) + y d + z n`` with s = +1 for a right
hand and -1 for a left hand (the mirror image), so no separate left model is needed.

Joint arrays ``J`` have shape (N, 5, 5, 3): fingers thumb..pinky, joints
[carpal, mcp, pip, dip, tip]; for the thumb [cmc, cmc, mcp, ip, tip] (Leap's zero-length thumb
metacarpal). Bone b of finger f runs from J[:, f, b] to J[:, f, b + 1].

Pose parameters ``P`` have shape (N, 5, 4), radians:
  fingers 1..4: [abduction (+ toward the thumb), mcp flexion, pip flexion, dip flexion]
  thumb 0:      [yaw in the palm plane from the direction toward the thumb side,
                 pitch out of the palm plane toward the palm side, mcp flexion, ip flexion]
Flexion bends toward the palm normal.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from runtime.geometry import cross
from schemas.domain import DomainError
from schemas.gesture import STATIC_GESTURES

D = np.pi / 180.0

# Adult reference anthropometry (m), from the wrist, right hand, local (x thumb side, y, z normal).
MCP_REF = np.array([
    [0.022, 0.025, 0.010],   # thumb CMC
    [0.028, 0.094, 0.0],     # index MCP
    [0.008, 0.092, 0.0],     # middle
    [-0.011, 0.086, -0.002],  # ring
    [-0.026, 0.079, -0.004],  # pinky
])
# Phalanx lengths: thumb (metacarpal, proximal, distal); fingers (proximal, intermediate, distal).
LEN_REF = np.array([
    [0.042, 0.031, 0.024],
    [0.039, 0.022, 0.016],
    [0.044, 0.026, 0.017],
    [0.041, 0.025, 0.017],
    [0.032, 0.018, 0.016],
])
WIDTH_REF = np.array([0.019, 0.017, 0.017, 0.016, 0.014])
BASE_SPLAY = np.array([0.0, 4.0, 0.0, -4.0, -9.0]) * D
SPREAD = np.array([0.0, 9.0, 1.5, -6.0, -13.0]) * D
PALM_FRACTION = 0.6  # palm centre = wrist + 0.6 (mean finger MCP - wrist)

# Joint limits (rad): rows = finger, cols = the 4 pose parameters (min, max).
LIMITS_LO = np.array([[-30, -25, -10, -10]] + [[-25, -30, -5, -5]] * 4) * D
LIMITS_HI = np.array([[95, 75, 80, 90]] + [[25, 100, 115, 90]] * 4) * D


@dataclass
class Users:
    """Anthropometry of N simulated users (or one user repeated)."""

    mcp: np.ndarray      # (N, 5, 3) MCP (thumb: CMC) from the wrist, local
    lengths: np.ndarray  # (N, 5, 3) phalanx lengths
    width: np.ndarray    # (N, 5) finger widths

    @property
    def n(self) -> int:
        return self.mcp.shape[0]

    def take(self, idx) -> "Users":
        return Users(self.mcp[idx], self.lengths[idx], self.width[idx])


def sample_users(rng: np.random.Generator, n: int, scale_range=(0.78, 1.2), bone_jitter=0.06) -> Users:
    """N users: an overall scale (hand lengths of about 15 to 23 cm), palm aspect and per-bone
    variation around the reference."""
    scale = rng.uniform(*scale_range, size=(n, 1, 1))
    aspect = rng.normal(1.0, 0.04, size=(n, 1, 1))   # palm wide vs long
    mcp = MCP_REF[None] * scale
    mcp = mcp * np.concatenate([aspect, 1.0 / aspect, np.ones_like(aspect)], axis=2)
    mcp = mcp + rng.normal(0, 0.0015, size=mcp.shape) * scale
    lengths = LEN_REF[None] * scale * rng.normal(1.0, bone_jitter, size=(n, 5, 3)).clip(0.85, 1.15)
    width = WIDTH_REF[None] * scale[:, :, 0] * rng.normal(1.0, 0.05, size=(n, 5))
    return Users(mcp, lengths, width)


def user_from_seed(seed: int) -> Users:
    """One simulated user, reproducibly from a seed."""
    return sample_users(np.random.default_rng(seed), 1)


# ----------------------------------------------------------------------------- forward kinematics

def forward_local(users: Users, P: np.ndarray) -> np.ndarray:
    """Joints (N, 5, 5, 3) of right hands in the local frame with the palm centre at the origin."""
    P = np.clip(P, LIMITS_LO, LIMITS_HI)
    n = P.shape[0]
    J = np.zeros((n, 5, 5, 3))
    mcp = users.mcp
    L = users.lengths
    # Fingers 1..4: carpal point near the wrist, MCP, then three phalanges in the flexion plane.
    J[:, 1:, 0] = mcp[:, 1:] * np.array([0.4, 0.12, 1.0])
    J[:, 1:, 1] = mcp[:, 1:]
    phi = BASE_SPLAY[None, 1:] + P[:, 1:, 0]
    u = np.stack([np.sin(phi), np.cos(phi), np.zeros_like(phi)], axis=-1)   # (N, 4, 3)
    nz = np.array([0.0, 0.0, 1.0])
    theta = np.cumsum(P[:, 1:, 1:], axis=-1)                                 # (N, 4, 3)
    for k in range(3):
        v = np.cos(theta[..., k, None]) * u + np.sin(theta[..., k, None]) * nz
        J[:, 1:, k + 2] = J[:, 1:, k + 1] + L[:, 1:, k, None] * v
    # Thumb: CMC (zero-length Leap metacarpal), metacarpal from yaw/pitch, then two phalanges.
    yaw, pitch = P[:, 0, 0], P[:, 0, 1]
    ut = np.stack([np.sin(yaw) * np.cos(pitch), np.cos(yaw) * np.cos(pitch), np.sin(pitch)], axis=-1)
    q = np.array([-0.6, 0.0, 0.8])
    w = q[None] - (ut @ q)[:, None] * ut
    w /= np.linalg.norm(w, axis=-1, keepdims=True)
    J[:, 0, 0] = J[:, 0, 1] = mcp[:, 0]
    J[:, 0, 2] = mcp[:, 0] + L[:, 0, 0, None] * ut
    t1 = P[:, 0, 2, None]
    t2 = t1 + P[:, 0, 3, None]
    J[:, 0, 3] = J[:, 0, 2] + L[:, 0, 1, None] * (np.cos(t1) * ut + np.sin(t1) * w)
    J[:, 0, 4] = J[:, 0, 3] + L[:, 0, 2, None] * (np.cos(t2) * ut + np.sin(t2) * w)
    palm = PALM_FRACTION * mcp[:, 1:].mean(axis=1)
    return J - palm[:, None, None, :]


def local_wrist(users: Users) -> np.ndarray:
    """Wrist (N, 3) in the palm-centred local frame."""
    return -PALM_FRACTION * users.mcp[:, 1:].mean(axis=1)


def place(local: np.ndarray, palm: np.ndarray, d: np.ndarray, nrm: np.ndarray, sign: np.ndarray) -> np.ndarray:
    """Local points (N, ..., 3) into the sensor frame. ``sign`` (N,) +1 right, -1 left."""
    e1 = cross(d, nrm) * sign[:, None]
    shape = (local.shape[0],) + (1,) * (local.ndim - 2) + (3,)
    return (palm.reshape(shape) + local[..., 0:1] * e1.reshape(shape)
            + local[..., 1:2] * d.reshape(shape) + local[..., 2:3] * nrm.reshape(shape))


@dataclass
class HandBatch:
    """N posed hands in the sensor frame (m)."""

    J: np.ndarray        # (N, 5, 5, 3)
    palm: np.ndarray     # (N, 3)
    wrist: np.ndarray    # (N, 3)
    direction: np.ndarray
    normal: np.ndarray
    sign: np.ndarray     # (N,) +1 right, -1 left
    width: np.ndarray    # (N, 5)


def pose_hands(users: Users, P: np.ndarray, palm: np.ndarray, d: np.ndarray, nrm: np.ndarray,
               sign: np.ndarray) -> HandBatch:
    """Forward kinematics and placement: a batch of hands in the sensor frame."""
    loc = forward_local(users, P)
    J = place(loc, palm, d, nrm, sign)
    wrist = place(local_wrist(users)[:, None, :], palm, d, nrm, sign)[:, 0]
    return HandBatch(J, palm.copy(), wrist, d.copy(), nrm.copy(), sign.astype(float), users.width)


# ----------------------------------------------------------------------------- orientations

def rot_axis(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotation matrices (N, 3, 3) about unit axes (N, 3) by angles (N,) (Rodrigues)."""
    axis = axis / np.linalg.norm(axis, axis=-1, keepdims=True)
    x, y, z = axis[:, 0], axis[:, 1], axis[:, 2]
    c, s = np.cos(angle), np.sin(angle)
    C = 1 - c
    return np.stack([
        np.stack([c + x * x * C, x * y * C - z * s, x * z * C + y * s], -1),
        np.stack([y * x * C + z * s, c + y * y * C, y * z * C - x * s], -1),
        np.stack([z * x * C - y * s, z * y * C + x * s, c + z * z * C], -1)], -2)


def random_rotations(rng: np.random.Generator, n: int) -> np.ndarray:
    """Uniform random rotations (N, 3, 3) from unit quaternions."""
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    x, y, z, w = q.T
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1)], -2)


def sample_orientations(rng: np.random.Generator, n: int, spread_deg: float = 45.0,
                        uniform_fraction: float = 0.35) -> tuple[np.ndarray, np.ndarray]:
    """Hand (direction, normal) pairs: a mixture of desk-style (palm down, fingers away from the
    user), shown-to-the-sensor (fingers up, palm away, as with a head-mounted sensor) and uniform."""
    kind = rng.uniform(size=n)
    d0 = np.where((kind < 0.5)[:, None], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0])
    n0 = np.where((kind < 0.5)[:, None], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0])
    R = rot_axis(rng.normal(size=(n, 3)), rng.normal(0, spread_deg * D, size=n))
    uni = rng.uniform(size=n) < uniform_fraction
    R[uni] = random_rotations(rng, int(uni.sum()))
    return np.einsum("nij,nj->ni", R, d0), np.einsum("nij,nj->ni", R, n0)


# ----------------------------------------------------------------------------- hand shapes

# Finger states: (MCP flexion, PIP flexion) ranges in degrees and DIP as a fraction of PIP.
# E extended, C curled, I a pointing index, L loosely curled, R relaxed.
_RANGES = {
    "E": ((-12, 25), (0, 30), (0.3, 0.8)),   # trackers report pointing fingers slightly bent
    "C": ((35, 90), (55, 105), (0.5, 0.9)),
    # A pointing index as trackers report it: often visibly bent at the knuckles (real Leap
    # pointing hands in taps and drawn strokes: straightness 0.87-0.93, PIP up to ~45 deg).
    "I": ((-12, 32), (0, 50), (0.3, 0.9)),
    # Fingers curled beside a pointing index, or in a fist that is not clenched: loosely, from
    # half to fully curled.
    "L": ((25, 90), (40, 105), (0.5, 0.9)),
    # Extended but relaxed, as open hands are held when nobody tells the hand to stretch: the
    # outer fingers bend more than the index (kept clear of "C", so it is never a curled finger).
    "R": ((5, 30), (12, 45), (0.4, 0.8)),
}
_THUMB = {
    "E": ((38, 75), (-15, 20), (0, 15), (0, 20)),
    "F": ((-15, 18), (28, 60), (15, 65), (10, 80)),
    "M": ((12, 40), (10, 35), (10, 45), (10, 60)),  # half folded: neither across the palm nor out
    "W": ((5, 30), (35, 70), (25, 65), (20, 80)),   # wrapped over curled fingers (fist)
    "A": ((0, 25), (15, 40), (0, 25), (0, 30)),     # laid forward along the index's side
}
# Gesture -> one state per digit (thumb, index, middle, ring, pinky); "[..]" is a choice, drawn
# per hand. Pinch is built by IK below. In a fist the thumb lies over the fingers, folded against
# them, half folded or laid forward along the index, and the outer fingers curl as loosely as beside a pointing
# index: only the index tells a fist from a pointing hand, never the thumb or the other fingers.
SHAPES = {
    "grab": "[WFMA]CLLL",
    "point": "[FMWA]ILLL",
    "two": "FEECC",
    "three": "EEECC",
    "four": "FE[ER][ER][ER]",
    "five": "EE[ER][ER][ER]",
    "thumbsup": "ECCCC",
    "pinch": "pEEEE",
}
if set(SHAPES) != set(STATIC_GESTURES):  # every gesture the catalogue names can be performed, and only those
    raise DomainError("people/hand_model.py SHAPES: "
                      + "; ".join([f"no hand shape for the catalogue's static gesture {g!r}"
                                   for g in STATIC_GESTURES if g not in SHAPES]
                                  + [f"shape {g!r} is no static gesture of the catalogue"
                                     for g in SHAPES if g not in STATIC_GESTURES]))
# Shapes outside the static set (explicit "no gesture" examples): other finger combinations.
NONE_COMBOS = ["FCECC", "FCCEC", "FCCCE", "FECCE", "EECCE", "ECCCE", "FCCEE", "FEEEC", "EEEEC",
               "FCEEE", "EECEE", "FECEE", "ECECC", "ECEEE", "FEECE", "EEECE", "FCECE"]
SPREAD_RANGE = {"five": (0.2, 1.3), "pinch": (0.0, 1.0)}
PINCH_WIDTH = (0.003, 0.045)    # thumb-index tip gap (m): tips pressed together to a wide pinch
NONE_MIN_PINCH_GAP = 0.035      # a "none" hand whose thumb tip is this close to the index tip is a pinch


def _uniform(rng, lo_hi, size):
    lo, hi = lo_hi
    return rng.uniform(lo, hi, size=size) * D


def _digit_states(combo: str) -> list[str]:
    """'[WF]C[ER]LL' -> ['WF', 'C', 'ER', 'L', 'L']: the states each digit may take."""
    out, i = [], 0
    while i < len(combo):
        if combo[i] == "[":
            j = combo.index("]", i)
            out.append(combo[i + 1:j])
            i = j + 1
        else:
            out.append(combo[i])
            i += 1
    if len(out) != 5:
        raise ValueError(f"hand shape {combo!r} must give 5 digit states, gives {len(out)}")
    return out


def sample_combo(rng: np.random.Generator, combo: str, n: int, spread=(0.0, 0.6)) -> np.ndarray:
    """Pose parameters (N, 5, 4) for a state string like 'FEECC' or '[WF]CLLL' (one state per
    digit, bracketed states drawn per hand)."""
    P = np.zeros((n, 5, 4))
    digits = _digit_states(combo)
    thumb = rng.choice([c if c in _THUMB else "E" for c in digits[0]], size=n)
    for ts in np.unique(thumb):       # sorted: the draws never depend on the hash seed
        rows = thumb == ts
        for k in range(4):
            P[rows, 0, k] = _uniform(rng, _THUMB[ts][k], int(rows.sum()))
    s = rng.uniform(*spread, size=n)
    for f in range(1, 5):
        P[:, f, 0] = s * SPREAD[f] + rng.normal(0, 2.0, n) * D
        states = rng.choice(list(digits[f]), size=n)
        for st in np.unique(states):
            rows = states == st
            m = int(rows.sum())
            (a, b), (c, e), (r0, r1) = _RANGES[st]
            P[rows, f, 1] = rng.uniform(a, b, m) * D
            P[rows, f, 2] = rng.uniform(c, e, m) * D
            P[rows, f, 3] = P[rows, f, 2] * rng.uniform(r0, r1, m)
    return P


def sample_shape(rng: np.random.Generator, gesture: str, n: int, users: Users | None = None,
                 width: np.ndarray | float | None = None) -> np.ndarray:
    """Pose parameters (N, 5, 4) of a static gesture (or 'none') with natural variation."""
    if gesture in ("none", "pinch") and users is None:    # both place the thumb tip against the index
        users = sample_users(rng, n)
    if gesture == "none":
        return _sample_none(rng, n, users)
    combo = SHAPES[gesture]
    P = sample_combo(rng, combo, n, spread=SPREAD_RANGE.get(gesture, (0.0, 0.6)))
    if gesture == "pinch":
        # the index from a precision pinch (bent a little) to an OK ring (bent hard at the knuckle)
        P[:, 1, 1] = rng.uniform(20, 75, n) * D
        P[:, 1, 2] = rng.uniform(25, 75, n) * D
        P[:, 1, 3] = P[:, 1, 2] * rng.uniform(0.3, 0.8, n)
        if width is None:
            width = rng.uniform(*PINCH_WIDTH, n)
        P = solve_pinch(users, P, width)
    return P


def pinch_error(users: Users, P: np.ndarray, width) -> np.ndarray:
    """|thumb-index tip distance - width| (m) per hand."""
    J = forward_local(users, P)
    return np.abs(np.linalg.norm(J[:, 0, 4] - J[:, 1, 4], axis=-1) - width)


def _sample_none(rng: np.random.Generator, n: int, users: Users) -> np.ndarray:
    """Other finger combinations (NONE_COMBOS). A hand whose thumb tip ends up at the index tip is
    a pinch whatever its other fingers do, so it is drawn again."""
    P = np.zeros((n, 5, 4))
    redraw = np.ones(n, bool)
    for _ in range(20):
        combos = rng.choice(NONE_COMBOS, size=int(redraw.sum()))
        rows = np.flatnonzero(redraw)
        for c in np.unique(combos):
            P[rows[combos == c]] = sample_combo(rng, c, int(np.sum(combos == c)))
        J = forward_local(users, P)
        redraw = np.linalg.norm(J[:, 0, 4] - J[:, 1, 4], axis=-1) < NONE_MIN_PINCH_GAP
        if not redraw.any():
            break
    return P


def solve_pinch(users: Users, P: np.ndarray, width, iters: int = 25) -> np.ndarray:
    """Thumb yaw/pitch/flexion (damped Gauss-Newton, finite differences) so the thumb tip sits at
    ``width`` (m) from the index tip, on the thumb's side of it."""
    n = P.shape[0]
    width = np.broadcast_to(np.asarray(width, float), (n,))
    P = _solve_pinch_once(users, P, width, iters)
    for _ in range(3):   # unreachable: bend the index further toward the thumb and solve again
        bad = pinch_error(users, P, width) > 0.003
        if not bad.any():
            break
        P[bad, 1, 1:3] += 12 * D
        P[bad] = _solve_pinch_once(users.take(bad), P[bad], width[bad], iters)
    return P


def _solve_pinch_once(users: Users, P: np.ndarray, width: np.ndarray, iters: int) -> np.ndarray:
    n = P.shape[0]
    P = P.copy()
    P[:, 0] = np.array([35, 30, 20, 20]) * D
    J = forward_local(users, P)
    idx_tip = J[:, 1, 4]
    toward = J[:, 0, 4] - idx_tip
    toward /= np.linalg.norm(toward, axis=1, keepdims=True)
    target = idx_tip + width[:, None] * toward
    eps = 1e-4
    for _ in range(iters):
        tip = forward_local(users, P)[:, 0, 4]
        r = tip - target
        Jac = np.zeros((n, 3, 4))
        for k in range(4):
            Pk = P.copy()
            Pk[:, 0, k] += eps
            Jac[:, :, k] = (forward_local(users, Pk)[:, 0, 4] - tip) / eps
        A = np.einsum("nik,nil->nkl", Jac, Jac) + 2e-5 * np.eye(4)
        step = np.linalg.solve(A, np.einsum("nik,ni->nk", Jac, r)[..., None])[..., 0]
        step = np.clip(step, -0.25, 0.25)
        P[:, 0] = np.clip(P[:, 0] - step, LIMITS_LO[0], LIMITS_HI[0])
    return P


def finger_extension(J: np.ndarray) -> np.ndarray:
    """Straightness (N, 5): tip-to-base distance over the chain length (1 = straight)."""
    seg = np.linalg.norm(np.diff(J[:, :, 1:], axis=2), axis=-1).sum(-1)
    return np.linalg.norm(J[:, :, 4] - J[:, :, 1], axis=-1) / np.maximum(seg, 1e-9)


# ----------------------------------------------------------------------------- training sets

def generate_static(rng: np.random.Generator, n_per_class: int, noise_mm: float = 1.5,
                    classes=STATIC_GESTURES + ("none",), left_fraction: float = 0.5,
                    palm_jitter_mm: float = 12.0, palm_depth_jitter_mm: float = 6.0,
                    direction_jitter_deg: float = 4.0) -> tuple[HandBatch, np.ndarray]:
    """Labelled hands of random users, shapes, orientations and positions, with sensor noise.

    Trackers disagree about where the palm centre is (moved along the hand by ``palm_jitter_mm``
    and out of the palm by ``palm_depth_jitter_mm``), and a Leap's hand direction is fitted apart from its finger bones (turned by
    ``direction_jitter_deg`` with the normal), so models rely on neither convention."""
    batches, labels = [], []
    for label, g in enumerate(classes):
        users = sample_users(rng, n_per_class)
        P = sample_shape(rng, g, n_per_class, users=users)
        P += rng.normal(0, 3.0 * D, size=P.shape)
        d, nrm = sample_orientations(rng, n_per_class)
        palm = np.stack([rng.uniform(-0.12, 0.12, n_per_class), rng.uniform(0.10, 0.40, n_per_class),
                         rng.uniform(-0.12, 0.12, n_per_class)], 1)
        sign = np.where(rng.uniform(size=n_per_class) < left_fraction, -1.0, 1.0)
        hb = pose_hands(users, P, palm, d, nrm, sign)
        hb.J = hb.J + rng.normal(0, noise_mm / 1000, size=hb.J.shape)
        hb.palm = (hb.palm + hb.direction * rng.normal(0, palm_jitter_mm / 1000, size=(n_per_class, 1))
                   + hb.normal * rng.normal(0, palm_depth_jitter_mm / 1000, size=(n_per_class, 1)))
        turn = rot_axis(rng.normal(size=(n_per_class, 3)), rng.normal(0, direction_jitter_deg * D, n_per_class))
        hb.direction = np.einsum("nij,nj->ni", turn, hb.direction)
        hb.normal = np.einsum("nij,nj->ni", turn, hb.normal)
        batches.append(hb)
        labels.append(np.full(n_per_class, label))
    return concat(batches), np.concatenate(labels)


def concat(batches: list[HandBatch]) -> HandBatch:
    return HandBatch(*(np.concatenate([getattr(b, f) for b in batches]) for f in
                       ("J", "palm", "wrist", "direction", "normal", "sign", "width")))
