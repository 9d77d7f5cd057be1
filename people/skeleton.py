"""Skeleton arrays <-> Leap-style Hand messages, and completion of partial keypoint skeletons.

Arrays (one per hand, or batched with a leading N): J (5, 5, 3) = per finger thumb..pinky the
bone-0 prev_joint then each bone's next_joint (fingers: carpal, MCP, PIP, DIP, tip; thumb: CMC,
CMC, MCP, IP, tip), palm, wrist, direction, normal (3,), metres, sensor frame.

Datasets rarely carry Leap's carpal points (the metacarpals' wrist ends) or the thumb CMC; they
are completed here with the same proportions the kinematic hand model uses, so imported and
generated skeletons agree.
"""
from __future__ import annotations

import numpy as np

from schemas.hand import Bone, Finger, Hand

from .hand_model import MCP_REF, PALM_FRACTION, WIDTH_REF

_REF_SIZE = float(np.linalg.norm(MCP_REF[1:].mean(axis=0)))
_CARPAL = np.array([0.4, 0.12, 1.0])


def _unit(v):
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-9)


def local_frame(wrist: np.ndarray, mcp4: np.ndarray, sign: np.ndarray):
    """(t, d, n, size) of N hands from the wrist (N, 3) and the four finger MCPs (N, 4, 3)."""
    dv = mcp4.mean(axis=1) - wrist
    size = np.linalg.norm(dv, axis=-1)
    d = _unit(dv)
    t = mcp4[:, 0] - mcp4[:, 3]
    t = _unit(t - np.sum(t * d, -1, keepdims=True) * d)
    n = sign[:, None] * np.cross(t, d)
    return t, d, n, size


def complete(wrist: np.ndarray, mcp4: np.ndarray, pip4: np.ndarray, dip4: np.ndarray, tip4: np.ndarray,
             thumb: np.ndarray, sign: np.ndarray, thumb_cmc: np.ndarray | None = None):
    """Full skeleton arrays from keypoints (N hands): finger MCP/PIP/DIP/tip (N, 4, 3), the thumb's
    MCP, IP, tip (N, 3, 3), optionally its CMC. Returns (J, palm, wrist, direction, normal)."""
    n_h = len(wrist)
    t, d, nrm, size = local_frame(wrist, mcp4, sign)
    R = np.stack([t, d, nrm], axis=1)                                 # local axes as rows
    rel = np.einsum("nij,nfj->nfi", R, mcp4 - wrist[:, None])          # MCPs in the local frame
    carpal = wrist[:, None] + np.einsum("nij,nfi->nfj", R, rel * _CARPAL)
    if thumb_cmc is None:
        thumb_cmc = wrist + np.einsum("nij,ni->nj", R, MCP_REF[0][None] * (size / _REF_SIZE)[:, None])
    J = np.empty((n_h, 5, 5, 3))
    J[:, 0, 0] = J[:, 0, 1] = thumb_cmc
    J[:, 0, 2:] = thumb
    J[:, 1:, 0] = carpal
    J[:, 1:, 1] = mcp4
    J[:, 1:, 2] = pip4
    J[:, 1:, 3] = dip4
    J[:, 1:, 4] = tip4
    palm = wrist + PALM_FRACTION * (mcp4.mean(axis=1) - wrist)
    return J, palm, wrist, d, nrm


def to_hand(J, palm, wrist, direction, normal, side: str, width=None, velocity=(0.0, 0.0, 0.0),
            confidence: float = 1.0) -> Hand:
    """One Hand message from skeleton arrays (metres)."""
    width = WIDTH_REF if width is None else width
    Jl = np.asarray(J, dtype=float).tolist()
    fingers = [Finger(bones=[Bone(prev_joint=tuple(Jl[f][b]), next_joint=tuple(Jl[f][b + 1]),
                                  width=float(width[f])) for b in range(4)]) for f in range(5)]
    ext = np.linalg.norm(np.asarray(J)[1:, 4] - np.asarray(J)[1:, 1], axis=-1)
    chain = np.linalg.norm(np.diff(np.asarray(J)[1:, 1:], axis=1), axis=-1).sum(-1)
    grab = float(np.clip((1.0 - ext / np.maximum(chain, 1e-9)) / 0.5, 0.0, 1.0).mean())
    pinch = float(np.clip(1.0 - (np.linalg.norm(np.asarray(J)[0, 4] - np.asarray(J)[1, 4]) - 0.015) / 0.06, 0.0, 1.0))
    return Hand(side=side, palm_position=tuple(map(float, palm)), palm_normal=tuple(map(float, normal)),
                direction=tuple(map(float, direction)), wrist=tuple(map(float, wrist)), fingers=fingers,
                palm_velocity=tuple(map(float, velocity)), grab_strength=grab, pinch_strength=pinch,
                confidence=float(confidence))


def from_hand(hand: Hand):
    """Skeleton arrays of one Hand message."""
    J = np.array([[b.prev_joint for b in f.bones] + [f.bones[3].next_joint] for f in hand.fingers])
    return (J, np.array(hand.palm_position), np.array(hand.wrist), np.array(hand.direction),
            np.array(hand.palm_normal))
