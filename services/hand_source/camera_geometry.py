"""Where a hand is in front of a camera, in metres, from MediaPipe's two landmark sets.

MediaPipe gives, per hand, 21 image landmarks (pixels: precise across the line of sight, no depth)
and 21 world landmarks (metres, the hand's shape, but about the hand's own centre: where the hand
is is lost). A perspective-n-point fit of the shape to the image (rotation and translation,
Gauss-Newton on the reprojection error from a closed-form translation-only start) recovers where
the shape is; each landmark is then put on its own image ray at the depth the fitted shape gives
it, so the lateral position comes from the image (~2 mm at 0.5 m per 2 px) and only the relative
depth from the shape model.

Frames: the optical frame (OpenCV: x right in the image, y down, z along the line of sight) for the
fit; hand frames are published in the camera's *sensor frame* (x right in the image, y up, z out of
the lens toward the scene's viewer, i.e. OpenGL's camera frame), a proper rotation of the optical
frame, so `HandFrame.sensor_pose` is the camera's pose in the world and chirality is kept.

One correction of MediaPipe's depth: a fist raised with its little finger's side to the camera
(the thumb hidden behind it) is given a straight thumb pointing away from the camera, its tip on
the image ray of the curled fingers but 5-12 cm behind them (measured on the sample footage): the
shape of a thumbs up. ``rest_hidden_thumb`` folds such a thumb onto the fingers.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

OPTICAL_TO_SENSOR = np.array([1.0, -1.0, -1.0])   # (x, y, z) optical -> sensor: 180 deg about x


@dataclass(frozen=True)
class Intrinsics:
    """A pinhole camera: focal lengths and principal point in pixels."""

    fx: float
    fy: float
    cx: float
    cy: float

    @classmethod
    def from_fov(cls, width: int, height: int, hfov_deg: float) -> "Intrinsics":
        """Square pixels, principal point at the centre, horizontal field of view ``hfov_deg``
        (a laptop webcam is about 60-70 degrees)."""
        if not 10.0 <= hfov_deg <= 170.0:
            raise ValueError(f"horizontal field of view must be 10..170 degrees, got {hfov_deg}")
        f = (width / 2.0) / math.tan(math.radians(hfov_deg) / 2.0)
        return cls(f, f, width / 2.0, height / 2.0)

    def project(self, P: np.ndarray) -> np.ndarray:
        """Optical-frame points (N, 3) -> pixels (N, 2)."""
        z = P[:, 2]
        return np.stack([self.fx * P[:, 0] / z + self.cx, self.fy * P[:, 1] / z + self.cy], axis=1)

    def rays(self, uv: np.ndarray) -> np.ndarray:
        """Pixels (N, 2) -> optical-frame ray directions scaled to unit depth (N, 3)."""
        return np.stack([(uv[:, 0] - self.cx) / self.fx, (uv[:, 1] - self.cy) / self.fy,
                         np.ones(len(uv))], axis=1)


def _skew(v: np.ndarray) -> np.ndarray:
    """Cross-product matrices (N, 3, 3) of vectors (N, 3)."""
    z = np.zeros(len(v))
    return np.stack([np.stack([z, -v[:, 2], v[:, 1]], -1), np.stack([v[:, 2], z, -v[:, 0]], -1),
                     np.stack([-v[:, 1], v[:, 0], z], -1)], -2)


def _rotation(w: np.ndarray) -> np.ndarray:
    """Rotation matrix of a rotation vector (Rodrigues)."""
    angle = float(np.linalg.norm(w))
    if angle < 1e-12:
        return np.eye(3)
    k = w / angle
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


def translation_only(uv: np.ndarray, shape: np.ndarray, K: Intrinsics) -> np.ndarray:
    """The translation t that best puts ``shape`` (N, 3, optical axes) on pixels ``uv``: linear
    least squares of fx (X + tx) = (u - cx)(Z + tz) and the same in y."""
    du, dv = uv[:, 0] - K.cx, uv[:, 1] - K.cy
    n = len(uv)
    A = np.zeros((2 * n, 3))
    A[:n, 0], A[:n, 2] = K.fx, -du
    A[n:, 1], A[n:, 2] = K.fy, -dv
    b = np.concatenate([du * shape[:, 2] - K.fx * shape[:, 0], dv * shape[:, 2] - K.fy * shape[:, 1]])
    return np.linalg.lstsq(A, b, rcond=None)[0]


def fit_pose(uv: np.ndarray, shape: np.ndarray, K: Intrinsics, rotate: bool = True,
             iterations: int = 6) -> tuple[np.ndarray, np.ndarray]:
    """(R, t) with ``shape @ R.T + t`` projecting onto ``uv`` (least squares in pixels)."""
    t = translation_only(uv, shape, K)
    R = np.eye(3)
    if t[2] <= 0.0:
        raise ValueError("hand behind the camera: landmarks and shape disagree")
    if not rotate:
        return R, t
    for _ in range(iterations):
        S = shape @ R.T
        P = S + t
        X, Y, Z = P[:, 0], P[:, 1], P[:, 2]
        J_proj = np.zeros((len(P), 2, 3))                 # d pixel / d point
        J_proj[:, 0, 0] = K.fx / Z
        J_proj[:, 0, 2] = -K.fx * X / Z ** 2
        J_proj[:, 1, 1] = K.fy / Z
        J_proj[:, 1, 2] = -K.fy * Y / Z ** 2
        J = np.concatenate([J_proj @ -_skew(S), J_proj], axis=2).reshape(-1, 6)   # d pixel / d (w, t)
        r = (K.project(P) - uv).reshape(-1)
        step = np.linalg.lstsq(J, -r, rcond=None)[0]
        R = _rotation(step[:3]) @ R
        t = t + step[3:]
        if np.linalg.norm(step[3:]) < 1e-6 and np.linalg.norm(step[:3]) < 1e-6:
            break
    return R, t


def locate(uv: np.ndarray, shape: np.ndarray, K: Intrinsics, rotate: bool = True,
           fold_hidden_thumb: bool = True) -> np.ndarray:
    """The 21 landmarks (N, 3) in metres in the optical frame: the fitted shape's depth, on each
    landmark's own image ray (with ``fold_hidden_thumb``, rest_hidden_thumb applied)."""
    uv = np.asarray(uv, float)
    shape = np.asarray(shape, float)
    R, t = fit_pose(uv, shape - shape.mean(axis=0), K, rotate=rotate)
    depth = (shape - shape.mean(axis=0)) @ R.T[:, 2] + t[2]
    P = K.rays(uv) * depth[:, None]
    return rest_hidden_thumb(P) if fold_hidden_thumb else P


THUMB_MCP, THUMB_IP, THUMB_TIP, WRIST, MIDDLE_MCP = 2, 3, 4, 0, 9
FINGER_BACKS = [6, 7, 10, 11]        # index and middle PIP and DIP: where a fist's thumb lies
THUMB_ON_FINGERS = 0.25              # image distance, hand sizes (wrist to middle knuckle)
THUMB_HIDDEN_BEHIND = 0.35           # depth behind those joints, hand sizes (about 3 cm)
THUMB_STRAIGHT = 0.95                # MCP-to-tip distance over the two bones' length: an extended thumb


def rest_hidden_thumb(P: np.ndarray) -> np.ndarray:
    """Landmarks (21, 3, optical frame, each on its image ray) with an extended thumb whose tip
    is on the curled fingers in the image and far behind them in depth, hidden by its own fist,
    read as a thumb folded over the fingers: its IP joint and tip slide forward along their image
    rays, the tip onto the fingers' front, the IP by its share of the thumb's length from the MCP. Such a thumb
    is MediaPipe's guess for a fist seen from its little finger's side (the thumb it cannot see
    made a thumbs up aimed away from the camera); a thumbs up aimed away from the camera really is
    read as a fist too, the price (a thumbs up is shown to a camera, not hidden from it). A tip
    off the fingers in the image, near them in depth, or a bent thumb is left alone."""
    size = float(np.linalg.norm(P[MIDDLE_MCP] - P[WRIST]))
    direction = P[:, :2] / P[:, 2:3]                              # image rays, at unit depth
    apart = np.linalg.norm(direction[FINGER_BACKS] - direction[THUMB_TIP], axis=1) * P[FINGER_BACKS, 2]
    under = [j for j, d in zip(FINGER_BACKS, apart) if d <= THUMB_ON_FINGERS * size]
    if not under:
        return P
    front = min(under, key=lambda j: P[j, 2])                    # the surface the camera sees there
    proximal = float(np.linalg.norm(P[THUMB_IP] - P[THUMB_MCP]))
    bones = proximal + float(np.linalg.norm(P[THUMB_TIP] - P[THUMB_IP]))
    straight = float(np.linalg.norm(P[THUMB_TIP] - P[THUMB_MCP])) / max(bones, 1e-9)
    forward = P[front, 2] - P[THUMB_TIP, 2]                       # negative: the tip is behind
    if -forward < THUMB_HIDDEN_BEHIND * size or straight < THUMB_STRAIGHT:
        return P
    out = P.copy()
    for j, along in ((THUMB_IP, proximal / max(bones, 1e-9)), (THUMB_TIP, 1.0)):   # more toward the tip
        out[j] = P[j] * (P[j, 2] + forward * along) / P[j, 2]
    return out


def to_sensor(P_optical: np.ndarray) -> np.ndarray:
    return np.asarray(P_optical, float) * OPTICAL_TO_SENSOR
