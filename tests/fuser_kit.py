"""Synthetic inputs for fuser and executor tests: hands that point, scenes, gesture streams.
The sensor pose is identity here, so sensor coordinates are world coordinates."""
from __future__ import annotations

from collections import deque

import numpy as np

import schemas
from schemas import Bone, Finger, Hand, HandFrame, HandGesture, Pose, SceneObject, SceneObjects, StaticGesture


def hand_pointing(palm, direction, normal=(0.0, 0.0, -1.0), side="right", aperture=None) -> Hand:
    """A hand at ``palm`` whose fingers run along ``direction``; ``aperture`` spreads the thumb tip
    from the index tip by that distance (m)."""
    palm, d = np.asarray(palm, float), np.asarray(direction, float)
    d /= np.linalg.norm(d)
    fingers = []
    for f in range(5):
        base = palm + 0.04 * d
        joints = [base + 0.025 * k * d for k in range(5)]
        if f == 0 and aperture is not None:
            joints[-1] = joints[-1] + np.cross(d, normal) * aperture
        bones = [Bone(prev_joint=vec(joints[k]), next_joint=vec(joints[k + 1])) for k in range(4)]
        fingers.append(Finger(bones=bones))
    return Hand(side=side, palm_position=vec(palm), palm_normal=vec(normal), direction=vec(d),
                wrist=vec(palm - 0.06 * d), fingers=fingers)


def vec(v) -> tuple:
    return tuple(float(x) for x in v)


def frame(stamp, seq, hands) -> HandFrame:
    return HandFrame(stamp=stamp, seq=seq, hands=hands, sensor_pose=Pose())


def static(stamp, seq, label, p=0.95, side="right") -> StaticGesture:
    probs = {g: (1 - p) / 8 for g in schemas.STATIC_GESTURES + ("none",)}
    probs[label] = p
    return StaticGesture(stamp=stamp, frame_seq=seq,
                         hands=[HandGesture(side=side, label=label, confidence=p, probabilities=probs)])


def scene(*objects) -> SceneObjects:
    """objects: (id, kind, (x, y, z)) triples; sizes from the kind."""
    sizes = {"bowl": (0.16, 0.16, 0.06), "drawer": (0.3, 0.3, 0.15)}
    return SceneObjects(objects=[SceneObject(id=i, kind=k, pose=Pose(position=p), size=sizes.get(k, (0.07, 0.07, 0.1)))
                                 for i, k, p in objects])


def perform(fuser, steps, rate=60.0, start=0.0, palm=(0.9, 0.0, 0.25), static_lag=0):
    """Drive a fuser through gesture steps: (label, seconds, aim[, palm normal]) where aim is a world
    point or None. Returns every output, then a hand-leave. Like the live pipeline, a frame precedes
    its gesture; ``static_lag`` frames later, when the static classifier lags the frames (a busy
    machine)."""
    out, t, seq = [], start, 0
    late: deque = deque()

    def show(hand_frame, gesture):
        nonlocal out
        out += fuser.handle("hand/frame", hand_frame)
        late.append(gesture)
        while len(late) > static_lag:
            out += fuser.handle("gesture/static", late.popleft())

    for label, seconds, aim, *normal in steps:
        for _ in range(int(seconds * rate)):
            direction = np.subtract(aim, palm) if aim is not None else (-1.0, 0.0, -0.3)
            aperture = 0.05 if label == "none" else None
            hand = hand_pointing(palm, direction, normal=normal[0] if normal else (0.0, 0.0, -1.0), aperture=aperture)
            show(frame(t, seq, [hand]), static(t, seq, label))
            t += 1.0 / rate
            seq += 1
    for _ in range(int(0.5 * rate) + static_lag):
        show(frame(t, seq, []), StaticGesture(stamp=t, frame_seq=seq))  # no hands: nothing to classify
        t += 1.0 / rate
        seq += 1
    return out


def of(outputs, topic):
    return [m for t, m in outputs if t == topic]
