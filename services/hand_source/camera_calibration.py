"""Where the camera is in the world, from fingertip touches: the user holds the index fingertip
still on a few known world points (table corners, marks), the camera source measures each in the
camera's sensor frame, and a rigid fit (Kabsch / Umeyama without scale) gives the camera pose
(`gesturebot calibrate camera`)."""
from __future__ import annotations

from typing import Optional

import numpy as np

from runtime.geometry import matrix_to_quat


def rigid_fit(camera_points: np.ndarray, world_points: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """(R, t, rms m) with world = R @ camera + t, least squares over >= 3 non-collinear pairs."""
    P, Q = np.asarray(camera_points, float), np.asarray(world_points, float)
    if P.shape != Q.shape or P.ndim != 2 or P.shape[1] != 3 or len(P) < 3:
        raise ValueError("a rigid fit needs the same number (>= 3) of camera and world points")
    pc, qc = P.mean(axis=0), Q.mean(axis=0)
    U, S, Vt = np.linalg.svd((P - pc).T @ (Q - qc))
    if S[1] < 1e-6 * max(S[0], 1e-12):
        raise ValueError("the points are (nearly) on one line: touch points that span a triangle")
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(Vt.T @ U.T))])
    R = Vt.T @ D @ U.T
    t = qc - R @ pc
    rms = float(np.sqrt(np.mean(np.sum((P @ R.T + t - Q) ** 2, axis=1))))
    return R, t, rms


def pose_settings(R: np.ndarray, t: np.ndarray) -> dict:
    """hand_source settings that place the camera: sensor_position, sensor_orientation (x, y, z, w)."""
    return {"sensor_position": [round(float(x), 4) for x in t],
            "sensor_orientation": [round(float(x), 5) for x in matrix_to_quat(R)]}


class StillPoint:
    """A fingertip held still: ``add(t, p)`` returns the median position once the tip has stayed
    within ``radius`` m of it for ``hold_s`` seconds, else None; a gap without the tip restarts."""

    def __init__(self, hold_s: float = 1.0, radius: float = 0.01, max_gap_s: float = 0.3) -> None:
        self.hold_s, self.radius, self.max_gap_s = hold_s, radius, max_gap_s
        self.samples: list[tuple[float, np.ndarray]] = []

    def add(self, t: float, p) -> Optional[np.ndarray]:
        p = np.asarray(p, float)
        if self.samples and t - self.samples[-1][0] > self.max_gap_s:
            self.samples.clear()
        self.samples.append((t, p))
        centre = np.median([q for _, q in self.samples], axis=0)
        while self.samples and np.linalg.norm(self.samples[0][1] - centre) > self.radius:
            self.samples.pop(0)                          # moved: only the still stretch counts
            centre = np.median([q for _, q in self.samples], axis=0) if self.samples else p
        if self.samples and self.samples[-1][0] - self.samples[0][0] >= self.hold_s:
            self.samples.clear()
            return centre
        return None
