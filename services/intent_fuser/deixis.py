"""Deixis: which object (or table point) a pointing ray means.

Each object in front of the hand gets a likelihood from its angular distance to the ray, widened by
its apparent angular radius (a big object close by is easier to hit), under Gaussian pointing noise
of ``sigma_deg``; a "nothing" alternative at ``max_angle_deg`` keeps a ray at empty table from
selecting whatever is least far off."""
from __future__ import annotations

import math
from typing import Optional

import numpy as np

from runtime.geometry import angle_between
from schemas import DeixisCandidate, SceneObject


def object_likelihoods(origin: np.ndarray, direction: np.ndarray, objects: list[SceneObject],
                       sigma_deg: float, max_angle_deg: float) -> list[DeixisCandidate]:
    """Normalised likelihoods of the objects in front of the ray, best first."""
    scored = []
    for obj in objects:
        centre = np.asarray(obj.pose.position)
        to_obj = centre - origin
        dist = float(np.linalg.norm(to_obj))
        if dist < 1e-6 or float(np.dot(to_obj, direction)) <= 0:
            continue
        angle = math.degrees(angle_between(direction, to_obj))
        radius = 0.5 * max(obj.size[0], obj.size[1])
        apparent = math.degrees(math.atan2(radius, dist))
        off = max(0.0, angle - 0.5 * apparent)  # half: a near, big object must not swallow its neighbours
        scored.append((obj.id, angle, math.exp(-0.5 * (off / sigma_deg) ** 2)))
    nothing = math.exp(-0.5 * (max_angle_deg / sigma_deg) ** 2)
    total = sum(s for *_, s in scored) + nothing
    cands = [DeixisCandidate(object_id=i, likelihood=s / total, angle_deg=a) for i, a, s in scored]
    return sorted(cands, key=lambda c: -c.likelihood)


def table_point(origin: np.ndarray, direction: np.ndarray, table_z: float = 0.0) -> Optional[tuple]:
    """Where the ray meets the table plane, if it points down at it."""
    if direction[2] >= -1e-6:
        return None
    t = (table_z - origin[2]) / direction[2]
    if t <= 0:
        return None
    p = origin + t * direction
    return (float(p[0]), float(p[1]), float(table_z))


def ray_frame(direction: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(side, up) unit vectors across a ray: side horizontal, up completing the frame."""
    side = np.cross(direction, (0.0, 0.0, 1.0))
    side = side / max(float(np.linalg.norm(side)), 1e-9)
    return side, np.cross(side, direction)


class PointingCalibration:
    """Learns a user's systematic pointing offset from their own confident selections and takes it
    off later rays. People point consistently beside what they mean (a few degrees, the same way
    each time); each pointing that selected its object clearly (the runner-up far behind) tells
    the residual (sideways, up) angle between the ray and that object; their running mean,
    clamped to ``max_deg``, is the correction."""

    def __init__(self, max_deg: float = 10.0, window: int = 20, confident_ratio: float = 0.5) -> None:
        self.max_rad = math.radians(max_deg)
        self.window = window
        self.confident_ratio = confident_ratio
        self.samples: list[tuple[float, float]] = []

    @property
    def offset(self) -> tuple[float, float]:
        if not self.samples:
            return (0.0, 0.0)
        side, up = np.mean(self.samples, axis=0)
        return (float(np.clip(side, -self.max_rad, self.max_rad)), float(np.clip(up, -self.max_rad, self.max_rad)))

    def correct(self, direction: np.ndarray) -> np.ndarray:
        side_off, up_off = self.offset
        if side_off == 0.0 and up_off == 0.0:
            return direction
        side, up = ray_frame(direction)
        d = direction - math.tan(side_off) * side - math.tan(up_off) * up
        return d / float(np.linalg.norm(d))

    def learn(self, rays: list[tuple[np.ndarray, np.ndarray]], target: np.ndarray, runner_up_ratio: float) -> None:
        """``rays``: the raw (origin, direction) of a pointing that selected ``target`` (a point)."""
        if not rays or runner_up_ratio > self.confident_ratio:
            return
        resid = []
        for origin, direction in rays:
            want = target - origin
            want = want / max(float(np.linalg.norm(want)), 1e-9)
            side, up = ray_frame(want)
            resid.append((math.atan2(float(np.dot(direction, side)), float(np.dot(direction, want))),
                          math.atan2(float(np.dot(direction, up)), float(np.dot(direction, want)))))
        self.samples.append(tuple(np.median(resid, axis=0)))
        self.samples = self.samples[-self.window:]
