"""Small rigid-body helpers shared by services (quaternions are (x, y, z, w), as on the bus)."""
from __future__ import annotations

import math

import numpy as np


def quat_to_matrix(q) -> np.ndarray:
    x, y, z, w = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def matrix_to_quat(m) -> tuple[float, float, float, float]:
    m = np.asarray(m, dtype=float)
    t = np.trace(m)
    if t > 0:
        s = np.sqrt(t + 1.0) * 2
        q = ((m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, 0.25 * s)
    else:
        i = int(np.argmax(np.diag(m)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = np.sqrt(1.0 + m[i, i] - m[j, j] - m[k, k]) * 2
        v = [0.0, 0.0, 0.0]
        v[i] = 0.25 * s
        v[j] = (m[j, i] + m[i, j]) / s
        v[k] = (m[k, i] + m[i, k]) / s
        q = (v[0], v[1], v[2], (m[k, j] - m[j, k]) / s)
    q = np.array(q)
    q /= np.linalg.norm(q)
    return tuple(float(c) for c in q)


def quat_about_z(angle: float) -> tuple[float, float, float, float]:
    return (0.0, 0.0, float(np.sin(angle / 2)), float(np.cos(angle / 2)))


def yaw_of(q) -> float:
    """Heading (rad) of a quaternion's x axis in the horizontal plane."""
    m = quat_to_matrix(q)
    return float(np.arctan2(m[1, 0], m[0, 0]))


def norm(v: np.ndarray) -> float:
    """``np.linalg.norm`` of a float vector, the same sum (sqrt of v.dot(v)) without its overhead:
    these run several times per hand frame."""
    return math.sqrt(v.dot(v))


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.cross`` of float64 3-vectors (..., 3): the same products and differences in the same
    order, so the same bits, without its generic axis handling."""
    if a.dtype != np.float64 or b.dtype != np.float64:
        return np.cross(a, b)
    if a.ndim == 1 and b.ndim == 1:
        (a0, a1, a2), (b0, b1, b2) = a.tolist(), b.tolist()
        return np.array((a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0))
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack((a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0), axis=-1)


def unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    n = norm(v) if v.ndim == 1 else np.linalg.norm(v)
    return v / n if n > 1e-12 else v


def angle_between(a, b) -> float:
    """Angle (rad) between two vectors, numerically safe."""
    a, b = unit(a), unit(b)
    return float(np.arctan2(norm(cross(a, b)), np.dot(a, b)))


def in_world(pose, point) -> np.ndarray:
    """A point given in the frame of ``pose`` (a Pose: e.g. a sensor's), in the world frame."""
    return quat_to_matrix(pose.orientation) @ np.asarray(point, dtype=float) + np.asarray(pose.position)
