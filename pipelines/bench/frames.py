"""Realistic synthetic messages for benchmarks and tests (not a benchmark itself)."""
from __future__ import annotations

import math

from schemas import Bone, Finger, Hand, HandFrame, Pose, SimState

LEAP_IN_WORLD = Pose(position=(1.05, 0.0, 0.0), orientation=(0.5, 0.5, 0.5, 0.5))


def _hand(side: str, t: float) -> Hand:
    sx = -1.0 if side == "left" else 1.0
    palm = (sx * 0.08 + 0.01 * math.sin(t), 0.22 + 0.02 * math.sin(0.5 * t), 0.02 * math.cos(t))
    fingers = []
    for f in range(5):
        base = (palm[0] + sx * (f - 2) * 0.018, palm[1], palm[2] - 0.03)
        bones, prev = [], base
        for b in range(4):
            length = 0.0 if (f == 0 and b == 0) else 0.045 - 0.008 * b
            nxt = (prev[0], prev[1] - 0.002 * b, prev[2] - length)
            bones.append(Bone(prev_joint=prev, next_joint=nxt, width=0.016))
            prev = nxt
        fingers.append(Finger(bones=bones))
    return Hand(side=side, palm_position=palm, palm_normal=(0.0, -1.0, 0.0), direction=(0.0, 0.0, -1.0),
                wrist=(palm[0], palm[1], palm[2] + 0.06), fingers=fingers, palm_velocity=(0.01, 0.0, 0.0),
                grab_strength=0.5 + 0.5 * math.sin(t), pinch_strength=0.2, confidence=0.98)


def hand_frame(seq: int, stamp: float, hands: int = 2) -> HandFrame:
    """A Leap-style two-hand frame (about 2.7 kB of msgpack)."""
    sides = ("left", "right")[:hands]
    return HandFrame(seq=seq, stamp=stamp, device_stamp=stamp, hands=[_hand(s, stamp) for s in sides],
                     sensor_pose=LEAP_IN_WORLD, source="synthetic")


def sim_state(step: int, stamp: float) -> SimState:
    return SimState(step=step, stamp=stamp, joints={"j1": 0.1 * step}, real_time_factor=1.0)
