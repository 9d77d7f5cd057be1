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
