"""Hand-shape features, vectorised over N hands.

Skeleton arrays (the same for live frames, datasets and the generator):
  J (N, 5, 5, 3): fingers thumb..pinky, joints = bone 0 prev_joint, then each bone's next_joint
                  (for fingers: carpal, MCP, PIP, DIP, tip; thumb: CMC, CMC, MCP, IP, tip), metres;
  palm, wrist, direction, normal (N, 3); sign (N,) +1 right hand, -1 left hand.

Two layouts:
* ``native`` (74): everything expressed in a hand frame built from the joints themselves (wrist,
  knuckles), mirrored so left hands look like right hands, lengths divided by the hand's size.
  It does not depend on where the hand is or how it is turned, and it has no angles, so nothing
  jumps when an angle wraps.
* ``leap57``: the original gesture toolbox's layout, exactly as its recordings hold it (Leap SDK v2):
  bone directions are ``Bone.direction``, which points from the bone's TIP toward its BASE
  (prev_joint - next_joint, normalised), while the hand direction points from the palm toward the
  fingers; every angle difference is PREVIOUS minus CURRENT; pitch = asin(-d_y), yaw =
  atan2(d_x, d_z) (Leap axes); nothing is wrapped:
  [0:2]   (pitch, yaw) of the wrist->palm direction minus that of the hand direction;
  [2:42]  per finger (thumb..pinky) and bone (metacarpal..distal) the (pitch, yaw) of the previous
          direction minus that of the bone (bone 0's previous: the hand direction). A zero-length
          bone (the thumb metacarpal) takes the next bone's direction;
  [42:57] distances (mm) between the fingertips and the palm, in itertools.combinations order of
          [thumb, index, middle, ring, pinky, palm].
  Because a bone points backward and the hand forward, bone 0's yaw difference sits near +-pi,
  where wrapping would jump: ``leap57_inputs`` gives a model the sine and cosine of every bone's
  angle difference instead, with the thumb's metacarpal folded into its proximal bone (a
  zero-length bone's direction is whatever the tracker makes up, but the sum of the two thumb
  differences is the thumb's proximal bone against the hand, whatever it made up). [0:2] is left
  out: where a tracker puts its wrist and palm centre is its convention, not the hand's shape.
"""
from __future__ import annotations

from itertools import combinations

import numpy as np

from runtime.geometry import cross

N_NATIVE = 74
N_LEAP57 = 57
_PAIRS6 = np.array(list(combinations(range(6), 2)))
_PAIRS5 = np.array(list(combinations(range(5), 2)))
PALM_FRACTION = 0.6


def hand_arrays(hands) -> tuple[np.ndarray, ...]:
    """Skeleton arrays from a list of schemas.Hand (sensor frame, metres)."""
    n = len(hands)
    J = np.empty((n, 5, 5, 3))
    palm = np.empty((n, 3))
    wrist = np.empty((n, 3))
    d = np.empty((n, 3))
    nrm = np.empty((n, 3))
    sign = np.empty(n)
    for i, h in enumerate(hands):
        J[i] = [[b.prev_joint for b in f.bones] + [f.bones[3].next_joint] for f in h.fingers]
        palm[i] = h.palm_position
        wrist[i] = h.wrist
        d[i] = h.direction
        nrm[i] = h.palm_normal
        sign[i] = 1.0 if h.side == "right" else -1.0
    return J, palm, wrist, d, nrm, sign


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-9)


def hand_frame(J: np.ndarray, wrist: np.ndarray, sign: np.ndarray):
    """(origin, t, d, n, size) from the joints: d wrist -> knuckles, t toward the thumb side,
    n out of the palm; origin the palm centre; size the wrist-knuckle distance."""
    knuckles = J[:, 1:, 1].mean(axis=1)
    dv = knuckles - wrist
    size = np.linalg.norm(dv, axis=-1)
    d = _unit(dv)
    t = J[:, 1, 1] - J[:, 4, 1]
    t = _unit(t - np.sum(t * d, -1, keepdims=True) * d)
    n = sign[:, None] * cross(t, d)
    origin = wrist + PALM_FRACTION * dv
    return origin, t, d, n, size


def native(J, palm, wrist, direction, normal, sign) -> np.ndarray:
    """The invariant layout (N, 74)."""
    origin, t, d, n, size = hand_frame(J, wrist, sign)
    R = np.stack([t, d, n], axis=1)                       # rows: local axes
    loc = np.einsum("nij,nfkj->nfki", R, J - origin[:, None, None, :]) / size[:, None, None, None]
    bones = _unit(np.diff(loc[:, :, 1:], axis=2))         # (N, 5, 3, 3): the three moving bones
    tips = loc[:, :, 4]
    tt = np.linalg.norm(tips[:, _PAIRS5[:, 0]] - tips[:, _PAIRS5[:, 1]], axis=-1)
    thumb_knuckles = np.linalg.norm(tips[:, 0:1] - loc[:, 1:, 1], axis=-1)
    n_h = len(J)
    return np.concatenate([bones.reshape(n_h, 45), tips.reshape(n_h, 15), tt, thumb_knuckles], axis=1)


def pitch_yaw(v: np.ndarray) -> np.ndarray:
    """(..., 2): pitch = asin(-v_y), yaw = atan2(v_x, v_z) of unit vectors (Leap axes)."""
    return np.stack([np.arcsin(np.clip(-v[..., 1], -1.0, 1.0)), np.arctan2(v[..., 0], v[..., 2])], axis=-1)


def bone_directions(J: np.ndarray) -> np.ndarray:
    """(N, 5, 4, 3) Leap SDK v2 ``Bone.direction``: unit(prev_joint - next_joint), tip -> base; a
    zero-length bone (the thumb metacarpal) takes the next bone's direction."""
    seg = -np.diff(J, axis=2)
    length = np.linalg.norm(seg, axis=-1, keepdims=True)
    dirs = seg / np.maximum(length, 1e-9)
    for b in (2, 1, 0):
        dirs[:, :, b] = np.where(length[:, :, b] > 1e-6, dirs[:, :, b], dirs[:, :, b + 1])
    return dirs


def leap57(J, palm, wrist, direction, normal, sign=None) -> np.ndarray:
    """The toolbox layout (N, 57), exactly as its recordings hold it; nothing wrapped."""
    n = len(J)
    hand_py = pitch_yaw(_unit(direction))
    out = np.empty((n, N_LEAP57))
    out[:, 0:2] = pitch_yaw(_unit(palm - wrist)) - hand_py
    py = pitch_yaw(bone_directions(J))                    # (N, 5, 4, 2)
    previous = np.concatenate([np.broadcast_to(hand_py[:, None, None, :], (n, 5, 1, 2)), py[:, :, :3]], axis=2)
    out[:, 2:42] = (previous - py).reshape(n, 40)
    pts = np.concatenate([J[:, :, 4], palm[:, None, :]], axis=1) * 1000.0
    out[:, 42:57] = np.linalg.norm(pts[:, _PAIRS6[:, 0]] - pts[:, _PAIRS6[:, 1]], axis=-1)
    return out


def leap57_inputs(X: np.ndarray) -> np.ndarray:
    """A model's input from leap57 rows (N, 57) -> (N, 91): sine and cosine of the thumb's
    metacarpal + proximal differences summed and of the other 36 bone differences, then the 15
    distances (mm)."""
    X = np.asarray(X, dtype=float)
    if X.ndim != 2 or X.shape[1] != N_LEAP57:
        raise ValueError(f"leap57 rows must have {N_LEAP57} columns, got shape {X.shape}")
    angles = np.concatenate([X[:, 2:4] + X[:, 4:6], X[:, 6:42]], axis=1)
    return np.concatenate([np.sin(angles), np.cos(angles), X[:, 42:57]], axis=1)


LAYOUTS = {"native": native, "leap57": leap57}
# How a model of each layout turns the layout's rows into its input (stored in the model file).
INPUTS = {"native": "native", "leap57": "leap57-bones-sincos"}
INPUT_TRANSFORMS = {"native": lambda X: np.asarray(X, dtype=float), "leap57-bones-sincos": leap57_inputs}


def compute(layout: str, J, palm, wrist, direction, normal, sign) -> np.ndarray:
    return LAYOUTS[layout](J, palm, wrist, direction, normal, sign)
