"""Geometry of one tracked hand, moved into the world frame: pointing ray, roll, pinch aperture."""
from __future__ import annotations

import numpy as np

from runtime.geometry import cross, quat_to_matrix, unit
from schemas import Hand, Pose

INDEX, THUMB = 1, 0


class WorldHand:
    """A hand with its sensor pose applied; vectors are numpy arrays in the world frame (m)."""

    def __init__(self, hand: Hand, sensor_pose: Pose) -> None:
        self.hand = hand
        self._rot = quat_to_matrix(sensor_pose.orientation)
        self._origin = np.asarray(sensor_pose.position)
        self.palm = self.point(hand.palm_position)
        self.direction = self.vector(hand.direction)
        self.normal = self.vector(hand.palm_normal)

    def point(self, p) -> np.ndarray:
        return self._rot @ np.asarray(p) + self._origin

    def vector(self, v) -> np.ndarray:
        return self._rot @ np.asarray(v)

    def tip(self, finger: int) -> np.ndarray:
        return self.point(self.hand.fingers[finger].bones[3].next_joint)

    def ray(self, mode: str) -> tuple[np.ndarray, np.ndarray]:
        """Origin and unit direction of the pointing ray: along the index finger (knuckle to tip)
        or along the palm direction from the palm centre."""
        if mode == "palm":
            return self.palm, unit(self.direction)
        index = self.hand.fingers[INDEX].bones
        knuckle, tip = self.point(index[1].prev_joint), self.point(index[3].next_joint)
        return tip, unit(tip - knuckle)

    def aperture(self) -> float:
        """Thumb-tip to index-tip distance (m)."""
        return float(np.linalg.norm(self.tip(THUMB) - self.tip(INDEX)))

    def roll(self) -> float:
        """Rotation of the palm about the hand direction (rad), 0 with the palm facing down,
        positive counter-clockwise about the direction (right-hand rule); continuous in -pi..pi."""
        d = unit(self.direction)
        down = np.array([0.0, 0.0, -1.0])
        ref = unit(down - np.dot(down, d) * d)
        n = unit(self.normal - np.dot(self.normal, d) * d)
        return float(np.arctan2(np.dot(d, cross(ref, n)), np.dot(ref, n)))

    def extended(self, finger: int, min_cos: float = 0.8) -> bool:
        """A finger is extended when its proximal and distal bones are nearly parallel."""
        bones = self.hand.fingers[finger].bones
        a = np.subtract(bones[1].next_joint, bones[1].prev_joint)
        b = np.subtract(bones[3].next_joint, bones[3].prev_joint)
        return float(np.dot(unit(a), unit(b))) > min_cos
