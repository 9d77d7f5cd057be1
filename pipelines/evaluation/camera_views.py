"""Hands of known pose seen through a pinhole camera, with MediaPipe-like noise, and how well
hand_source's camera geometry recovers them (palm position, pointing ray).

Hands come from the kinematic hand model (random users, every static shape, orientations of a
hand held up in front of a webcam) with the palm at ``distance`` m along the line of sight,
anywhere in the middle 60 % of the image. Their 21 MediaPipe landmarks are projected through the
camera (``px_noise`` px Gaussian per coordinate on the image landmarks) and, about their own
centroid, form the world landmarks (``world_noise_m`` per coordinate). Truth and estimate go
through the same skeleton completion and the fuser's ray definition (index knuckle -> tip).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from people import hand_model as hm
from services.hand_source.camera_geometry import Intrinsics, locate, to_sensor
from services.hand_source.importers import landmarks_to_hand

INDEX_KNUCKLE, INDEX_TIP = 5, 8
INDEX_EXTENDED = ("point", "two", "three", "four", "five")   # shapes a pointing ray is read from
POSES = ("shown", "pointing", "fist_raised")


def skeleton_landmarks(J: np.ndarray, wrist: np.ndarray) -> np.ndarray:
    """Hand-model skeletons (N, 5, 5, 3) + wrists (N, 3) -> MediaPipe's 21 landmarks (N, 21, 3)."""
    thumb = J[:, 0, 1:5]                        # CMC, MCP, IP, tip
    fingers = J[:, 1:, 1:5].reshape(len(J), 16, 3)
    return np.concatenate([wrist[:, None], thumb, fingers], axis=1)


@dataclass
class Views:
    truth: np.ndarray        # (N, 21, 3) landmarks, sensor frame of the camera (m)
    uv: np.ndarray           # (N, 21, 2) noisy image landmarks (px)
    world: np.ndarray        # (N, 21, 3) noisy world landmarks about their centroid, optical axes (m)
    sides: list[str]
    gestures: list[str]


def make_views(n: int, K: Intrinsics, width: int, height: int, distance: float = 0.5,
               px_noise: float = 2.0, world_noise_m: float = 0.005, world_tilt_deg: float = 0.0,
               pose: str = "shown", seed: int = 0) -> Views:
    """``pose``: ``shown`` (every static shape, fingers up and the palm to the camera, turned up to
    45 deg: the index lies across the line of sight, the worst case for depth noise), ``pointing``
    (the point shape, the index aimed past the camera at the scene behind it, up to 60 deg off the
    line of sight, as a user facing the camera points at the table) or ``fist_raised`` (a fist or a
    thumbs up raised fingers up, the palm toward the body's middle, so the thumb side faces the
    user and the camera sees the little finger's side, turned up to 30 deg: the sample footage's
    raised fist). ``world_tilt_deg``: the world landmarks turned by this much about a random axis against the
    camera (MediaPipe's are not aligned with it: on the sample footage a fit turns them 12-15 deg)."""
    rng = np.random.default_rng(seed)
    users = hm.sample_users(rng, n)
    if pose not in POSES:
        raise ValueError(f"pose must be one of {POSES}, got {pose!r}")
    gestures = {"shown": lambda: rng.choice(hm.STATIC_GESTURES, size=n), "pointing": lambda: np.full(n, "point"),
                "fist_raised": lambda: rng.choice(["grab", "thumbsup"], size=n)}[pose]()
    P = np.concatenate([hm.sample_shape(rng, g, 1, users=users.take([i])) for i, g in enumerate(gestures)])
    if pose == "shown":   # fingers up, palm to the camera (sensor z points from the scene to the camera)
        d0, n0, spread = np.tile([0.0, 1.0, 0.0], (n, 1)), np.tile([0.0, 0.0, 1.0], (n, 1)), 45
    elif pose == "pointing":   # fingers toward the camera, palm down
        d0, n0, spread = np.tile([0.0, 0.0, 1.0], (n, 1)), np.tile([0.0, -1.0, 0.0], (n, 1)), 60
    else:                 # fingers up, the palm toward the body's middle (sideways)
        d0, n0, spread = np.tile([0.0, 1.0, 0.0], (n, 1)), np.tile([1.0, 0.0, 0.0], (n, 1)), 30
    R = hm.rot_axis(rng.normal(size=(n, 3)), np.radians(rng.uniform(0, spread, n)))
    d, nrm = np.einsum("nij,nj->ni", R, d0), np.einsum("nij,nj->ni", R, n0)
    # palm anywhere in the middle 60 % of the image at ``distance`` along the line of sight
    u = rng.uniform(0.2, 0.8, n) * width
    v = rng.uniform(0.2, 0.8, n) * height
    ray = K.rays(np.stack([u, v], 1))
    palm = to_sensor(ray / np.linalg.norm(ray, axis=1, keepdims=True) * distance)
    sign = np.where(rng.uniform(size=n) < 0.5, -1.0, 1.0)
    if pose == "fist_raised":   # a right hand's palm faces the image's right, a left hand's its left
        nrm = sign[:, None] * nrm
    hb = hm.pose_hands(users, P, palm, d, nrm, sign)
    truth = skeleton_landmarks(hb.J, hb.wrist)
    optical = to_sensor(truth)                                        # the same flip both ways
    uv = np.stack([K.project(p) for p in optical]) + rng.normal(0, px_noise, (n, 21, 2))
    tilt = hm.rot_axis(rng.normal(size=(n, 3)), np.full(n, math.radians(world_tilt_deg)))
    world = np.einsum("nij,nkj->nki", tilt, optical - optical.mean(axis=1, keepdims=True))
    world = world + rng.normal(0, world_noise_m, (n, 21, 3))
    return Views(truth, uv, world, ["right" if s > 0 else "left" for s in sign], [str(g) for g in gestures])


def _ray(landmarks: np.ndarray) -> np.ndarray:
    d = landmarks[INDEX_TIP] - landmarks[INDEX_KNUCKLE]
    return d / np.linalg.norm(d)


def _palm(landmarks: np.ndarray, side: str) -> np.ndarray:
    return np.asarray(landmarks_to_hand(landmarks, side).palm_position)


def errors(views: Views, K: Intrinsics, rotate: bool = True) -> dict[str, np.ndarray]:
    """Per hand: palm position error (m) and depth error (m); per hand with the index extended:
    pointing-ray direction error (deg)."""
    palm_err, ray_err, depth_err = [], [], []
    for truth, uv, world, side, gesture in zip(views.truth, views.uv, views.world, views.sides, views.gestures):
        est = to_sensor(locate(uv, world, K, rotate=rotate))
        p_true, p_est = _palm(truth, side), _palm(est, side)
        palm_err.append(np.linalg.norm(p_est - p_true))
        depth_err.append(abs(np.linalg.norm(p_est) - np.linalg.norm(p_true)))
        if gesture in INDEX_EXTENDED:
            cos = float(np.clip(np.dot(_ray(truth), _ray(est)), -1.0, 1.0))
            ray_err.append(math.degrees(math.acos(cos)))
    return {"palm_m": np.array(palm_err), "ray_deg": np.array(ray_err), "depth_m": np.array(depth_err)}


def classified(views: Views, K: Intrinsics, fold_hidden_thumb: bool = True) -> np.ndarray:
    """The static classifier's top class (its shipped model) for each view's estimated hand."""
    from services.static_classifier.node import StaticClassifier

    hands = [landmarks_to_hand(to_sensor(locate(uv, world, K, fold_hidden_thumb=fold_hidden_thumb)), side)
             for uv, world, side in zip(views.uv, views.world, views.sides)]
    return np.array([g.label for g in StaticClassifier().classify(hands)])
