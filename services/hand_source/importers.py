"""File sources for hand_source: each returns ([(time s, [Hand, ...]), ...], fps).

* replay: hand/frame messages of a gesturebot MCAP recording (msgpack), timed by their stamps;
* sfinge3d: a SFINGE3D file (dataset_reader.py), 20 fps;
* toolbox_json: the original gesture toolbox's JSON recordings: a list of frames (or
  ``{"frames": [...]}``), each with ``hands``: palm_position, direction, palm_normal,
  fingers[5].bones[4].prev_joint/next_joint, millimetres, Leap axes; the side from ``type`` /
  ``is_left`` / ``side``; the wrist from ``wrist`` / ``wrist_position`` / ``arm.next_joint``, else
  estimated from the metacarpals; ``timestamp`` (us) when present, else ``fps`` (default 60);
* mediapipe: a CSV of MediaPipe HandLandmarker output (``wx0..wz20`` world landmarks, metres);
  videos, webcams and streams are the ``camera`` source (camera.py), frame by frame.
"""
from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from schemas.hand import HandFrame

from people.hand_model import PALM_FRACTION
from people.skeleton import complete, to_hand

HOLD_AT = np.array([0.0, 0.20, 0.0])   # datasets without a sensor origin are shown 20 cm above it


def load_frames(source: str, path: str):
    loaders = {"replay": replay_frames, "sfinge3d": sfinge3d_frames, "toolbox_json": toolbox_frames,
               "mediapipe": mediapipe_frames}
    return loaders[source](path)


def replay_frames(path: str):
    from mcap.reader import make_reader

    from runtime.codec import decode

    frames = []
    with open(path, "rb") as f:
        for _, channel, message in make_reader(f).iter_messages():
            if channel.topic.endswith("hand/frame"):
                frame = decode(message.data, HandFrame)
                frames.append((frame.stamp, frame.hands))
    frames.sort(key=lambda x: x[0])
    if not frames:
        return [], 60.0
    stamps = np.array([t for t, _ in frames])
    dt = np.median(np.diff(stamps)) if len(stamps) > 1 else 1 / 60
    return [(t - stamps[0], h) for t, h in frames], float(1.0 / max(dt, 1e-3))


def sfinge3d_frames(path: str):
    from . import dataset_reader as sfinge3d

    J, palm, wrist, d, n, _ = sfinge3d.read(path)
    return [(i / sfinge3d.FPS, [to_hand(J[i], palm[i], wrist[i], d[i], n[i], "right")])
            for i in range(len(J))], sfinge3d.FPS


def _side(h: dict) -> str:
    if "type" in h:
        return "left" if str(h["type"]).lower().startswith("l") else "right"
    if "is_left" in h:
        return "left" if h["is_left"] else "right"
    return "left" if str(h.get("side", "right")).lower().startswith("l") else "right"


def toolbox_hand(h: dict):
    """One toolbox JSON hand -> Hand (mm -> m)."""
    mm = 1e-3
    J = np.array([[f["bones"][b]["prev_joint"] for b in range(4)] + [f["bones"][3]["next_joint"]]
                  for f in h["fingers"]], dtype=float) * mm
    palm = np.asarray(h["palm_position"], float) * mm
    wrist = h.get("wrist", h.get("wrist_position", (h.get("arm") or {}).get("next_joint")))
    wrist = np.asarray(wrist, float) * mm if wrist is not None else J[1:, 0].mean(axis=0)
    return to_hand(J, palm, wrist, np.asarray(h["direction"], float), np.asarray(h["palm_normal"], float), _side(h))


def toolbox_frames(path: str, fps: float = 60.0):
    data = json.loads(Path(path).read_text())
    frames = data["frames"] if isinstance(data, dict) else data
    out, stamps = [], []
    for i, fr in enumerate(frames):
        hands = [toolbox_hand(h) for h in fr.get("hands", [])]
        ts = fr.get("timestamp")
        stamps.append(ts * 1e-6 if ts is not None else i / fps)
        out.append(hands)
    stamps = np.asarray(stamps) - (stamps[0] if stamps else 0.0)
    if len(stamps) > 1 and np.median(np.diff(stamps)) > 0:
        fps = float(1.0 / np.median(np.diff(stamps)))
    return list(zip(stamps.tolist(), out)), fps


MEDIAPIPE_FINGERS = np.array([[5, 6, 7, 8], [9, 10, 11, 12], [13, 14, 15, 16], [17, 18, 19, 20]])


def landmarks_to_hand(p: np.ndarray, side: str, confidence: float = 1.0):
    """21 landmarks in MediaPipe's order, already in the sensor frame (m), -> Hand."""
    p = np.asarray(p, float).reshape(21, 3)
    sign = np.array([1.0 if side == "right" else -1.0])
    q = p[MEDIAPIPE_FINGERS]                               # (4, 4, 3)
    J, palm, wrist, d, n = complete(p[None, 0], q[None, :, 0], q[None, :, 1], q[None, :, 2], q[None, :, 3],
                                    p[None, 2:5], sign, thumb_cmc=p[None, 1])
    return to_hand(J[0], palm[0], wrist[0], d[0], n[0], side, confidence=confidence)


def mediapipe_to_hand(world: np.ndarray, handedness: str, at=HOLD_AT):
    """21 MediaPipe world landmarks (m; x right, y down, z away from the camera) -> Hand in Leap
    axes (y up, z toward the user), its palm placed at ``at``. MediaPipe names the hand as seen in
    a mirrored (selfie) image; pass the side you want reported."""
    p = np.asarray(world, float).reshape(21, 3) * np.array([1.0, -1.0, -1.0])
    side = "left" if handedness.lower().startswith("l") else "right"
    palm = p[0] + PALM_FRACTION * (p[MEDIAPIPE_FINGERS[:, 0]].mean(axis=0) - p[0])   # as skeleton.complete
    return landmarks_to_hand(p + (np.asarray(at) - palm), side)


def mediapipe_frames(path: str, fps: float = 30.0):
    if not str(path).lower().endswith(".csv"):
        raise ValueError(f"source 'mediapipe' reads a landmark CSV, got {path!r}; "
                         "for a video, webcam or stream use source=camera")
    by_frame: dict[tuple[str, int], list] = {}
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            world = [float(row[f"w{a}{k}"]) for k in range(21) for a in "xyz"]
            by_frame.setdefault((row["source"], int(row["frame"])), []).append(mediapipe_to_hand(world, row["handedness"]))
    keys = sorted(by_frame)
    return [(i / fps, by_frame[k]) for i, k in enumerate(keys)], fps
