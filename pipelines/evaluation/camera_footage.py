"""The camera source and the static classifier on real footage: ../shared/data/mediapipe_samples
(Apache-2.0, google-ai-edge/mediapipe-samples), labelled here by looking at the frames.

Segments (frame ranges, inclusive) where a shown static gesture is *held* (the hand still and the
shape formed), and the moving stretches around them, reported apart:

* hand_landmarker_test_video.mp4 (640x360, 25 fps, one right hand): 0-39 the hand comes up and
  opens (relaxed, half-closed: no label); 40-201 open palm held (five).
* gesture_recognizer_test_video.mp4 (1280x720, 25 fps, one right hand): 0-23 no hand; 24-51 a fist
  raised from the chin to above the head, seen from its back, the thumb across the front (grab,
  moving); 52-63 the thumb comes up and the hand settles (no label); 64-194 thumbs up held.
"""
from __future__ import annotations

import csv
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

SAMPLES = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "mediapipe_samples"
SEGMENTS = {
    "hand_landmarker_test_video.mp4": [(40, 201, "five", "held")],
    "gesture_recognizer_test_video.mp4": [(24, 51, "grab", "moving"), (64, 194, "thumbsup", "held")],
}
SIZES = {"hand_landmarker_test_video.mp4": (640, 360), "gesture_recognizer_test_video.mp4": (1280, 720)}


@dataclass
class FootageRun:
    video: str
    labels: dict[int, str] = field(default_factory=dict)     # frame index -> top class (frames with a hand)
    frames: int = 0
    wall_s: float = 0.0                                       # source + classifier, as fast as possible
    cpu_s: float = 0.0                                        # CPU time of the process (all threads) meanwhile
    track_ms: float = 0.0                                     # tracker + geometry per frame (mean)
    classify_ms: float = 0.0                                  # static classifier per frame (mean)

    @property
    def fps(self) -> float:
        return self.frames / self.wall_s if self.wall_s else 0.0

    @property
    def cpu_ms(self) -> float:
        """CPU per frame: what one free core's frame rate follows (1000 / cpu_ms) on a busy machine."""
        return 1000.0 * self.cpu_s / max(self.frames, 1)

    def segments(self) -> list[dict]:
        out = []
        for first, last, label, kind in SEGMENTS[self.video]:
            span = range(first, last + 1)
            hits = sum(self.labels.get(i) == label for i in span)
            out.append({"video": self.video, "frames": f"{first}-{last}", "gesture": label, "kind": kind,
                        "n": len(span), "with_hand": sum(i in self.labels for i in span), "recognised": hits,
                        "rate": hits / len(span)})
        return out


def run_footage(video: str, folder: Path | None = None, settings: dict | None = None) -> FootageRun:
    """Every frame of ``video`` through hand_source (camera, as fast as possible, with ``settings``
    added) and the static classifier, in-process, on this thread and the source's two."""
    from pipelines.engines.catalog import make_node

    path = (folder or SAMPLES) / video
    src = make_node("hand_source", {"source": "camera", "path": str(path), "realtime": False, "image_hz": 0,
                                    **(settings or {})})
    clf = make_node("static_classifier")
    run = FootageRun(video)
    classify_s = 0.0
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        while src.exit_code is None:
            outputs = src.tick(time.time())
            for topic, frame in outputs:
                run.frames += 1
                started = time.perf_counter()
                gestures = clf.handle(topic, frame)
                classify_s += time.perf_counter() - started
                for _, msg in gestures:
                    for hand in msg.hands:
                        run.labels[frame.seq] = hand.label
            if not outputs:
                time.sleep(0.001)
    finally:
        run.wall_s, run.cpu_s = time.perf_counter() - t0, time.process_time() - c0
        run.track_ms = src.service_status()["process_ms"]
        src.close()
    run.classify_ms = 1000.0 * classify_s / max(run.frames, 1)
    return run


def landmark_rows_recognised(csv_path: Path, fold_hidden_thumb: bool = True,
                             hfov_deg: float = 60.0) -> dict[str, tuple[int, int]]:
    """The static classifier on MediaPipe's own landmarks of the sample videos
    (mediapipe_landmarks.csv: image and world landmarks per frame), through the camera geometry:
    ``video:frames:gesture`` -> (frames recognised, frames in the segment). No MediaPipe run, so
    it isolates the conversion from the tracker."""
    from services.hand_source.camera_geometry import Intrinsics, locate, to_sensor
    from services.hand_source.importers import landmarks_to_hand
    from services.static_classifier.node import StaticClassifier

    clf = StaticClassifier()
    labels: dict[tuple[str, int], str] = {}
    with open(csv_path, newline="") as f:
        for row in csv.DictReader(f):
            if row["source"] not in SEGMENTS or row["hand"] != "0":
                continue
            w, h = SIZES[row["source"]]
            uv = np.array([[float(row[f"x{k}"]) * w, float(row[f"y{k}"]) * h] for k in range(21)])
            world = np.array([[float(row[f"w{a}{k}"]) for a in "xyz"] for k in range(21)])
            side = "left" if row["handedness"].lower().startswith("l") else "right"
            points = locate(uv, world, Intrinsics.from_fov(w, h, hfov_deg), fold_hidden_thumb=fold_hidden_thumb)
            labels[row["source"], int(row["frame"])] = clf.classify([landmarks_to_hand(to_sensor(points), side)])[0].label
    return {f"{video}:{first}-{last}:{label}": (sum(labels.get((video, i)) == label for i in range(first, last + 1)),
                                                last - first + 1)
            for video, segments in SEGMENTS.items() for first, last, label, _ in segments}
